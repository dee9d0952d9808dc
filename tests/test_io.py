"""Output writers: atomic replacement, VTU/PVD snapshots, NetCDF + CSV time series."""
from __future__ import annotations

import base64
import csv
import importlib.util
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from overwash.io import atomic_path, atomic_write_bytes, atomic_write_text
from overwash.io.timeseries import write_timeseries
from overwash.io.vtk import PVDSeries, read_pvd, read_vtu, write_vtu


# ---------------------------------------------------------------- atomic


def test_atomic_write_replaces_and_leaves_no_temp(tmp_path: Path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "one\n")
    atomic_write_text(p, "two\r\n")
    assert p.read_bytes() == b"two\r\n"  # no newline translation
    atomic_write_bytes(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    assert sorted(os.listdir(tmp_path)) == ["a.txt"]


def test_atomic_file_permissions_follow_umask(tmp_path: Path):
    p = tmp_path / "perm.txt"
    atomic_write_text(p, "x")
    ref = tmp_path / "ref.txt"
    ref.write_text("x")
    assert (p.stat().st_mode & 0o777) == (ref.stat().st_mode & 0o777)


def test_atomic_path_failure_keeps_old_file(tmp_path: Path):
    p = tmp_path / "keep.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            assert tmp.parent == tmp_path and tmp.exists()
            tmp.write_text("half-writ")
            raise RuntimeError("crash mid-write")
    assert p.read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["keep.txt"]


def test_atomic_path_success(tmp_path: Path):
    p = tmp_path / "new.bin"
    with atomic_path(p) as tmp:
        tmp.write_bytes(b"abc")
        assert not p.exists()  # nothing visible until the block ends
    assert p.read_bytes() == b"abc"


# ---------------------------------------------------------------- VTU / PVD

_NP = {"Float32": "<f4", "Float64": "<f8", "Int32": "<i4", "Int64": "<i8", "UInt8": "u1"}


def _decode_independently(el: ET.Element) -> np.ndarray:
    # Written here from the format description, not with the module's decoder: an 8-byte
    # UInt64 byte count base64-encoded on its own (12 characters), then the data.
    text = el.text.strip()
    (nbytes,) = np.frombuffer(base64.b64decode(text[:12]), dtype="<u8")
    raw = base64.b64decode(text[12:])
    assert len(raw) == nbytes
    return np.frombuffer(raw, dtype=_NP[el.get("type")])


def _sample(n=7, seed=1):
    rng = np.random.default_rng(seed)
    pos = rng.random((n, 2))
    data = {
        "pressure": rng.normal(size=n) * 1e3,
        "velocity": rng.normal(size=(n, 2)),
        "id": np.arange(n, dtype=np.int64) * 3,
        "kind": np.arange(n, dtype=np.int32) % 3,
        "free_surface": np.arange(n) % 2 == 0,
        "normal3": rng.normal(size=(n, 3)),
    }
    return pos, data


def test_vtu_xml_roundtrip_exact(tmp_path: Path):
    pos, data = _sample()
    n = len(pos)
    path = tmp_path / "s.vtu"
    write_vtu(path, pos, data, time=0.25)
    root = ET.parse(path).getroot()
    assert root.get("type") == "UnstructuredGrid"
    assert root.get("byte_order") == "LittleEndian" and root.get("header_type") == "UInt64"
    piece = root.find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == str(n) and piece.get("NumberOfCells") == str(n)

    pts = piece.find("Points/DataArray")
    assert pts.get("NumberOfComponents") == "3" and pts.get("type") == "Float64"
    xyz = _decode_independently(pts).reshape(n, 3)
    np.testing.assert_array_equal(xyz[:, :2], pos)
    np.testing.assert_array_equal(xyz[:, 2], 0.0)

    arrays = {el.get("Name"): el for el in piece.findall("PointData/DataArray")}
    assert list(arrays) == list(data)
    assert {k: el.get("type") for k, el in arrays.items()} == {
        "pressure": "Float64", "velocity": "Float64", "id": "Int64", "kind": "Int32",
        "free_surface": "UInt8", "normal3": "Float64"}
    np.testing.assert_array_equal(_decode_independently(arrays["pressure"]), data["pressure"])
    vel = _decode_independently(arrays["velocity"]).reshape(n, 3)
    np.testing.assert_array_equal(vel[:, :2], data["velocity"])
    np.testing.assert_array_equal(vel[:, 2], 0.0)
    np.testing.assert_array_equal(_decode_independently(arrays["normal3"]).reshape(n, 3), data["normal3"])
    np.testing.assert_array_equal(_decode_independently(arrays["id"]), data["id"])
    np.testing.assert_array_equal(_decode_independently(arrays["kind"]), data["kind"])
    np.testing.assert_array_equal(_decode_independently(arrays["free_surface"]), data["free_surface"].astype(np.uint8))

    cells = {el.get("Name"): _decode_independently(el) for el in piece.findall("Cells/DataArray")}
    np.testing.assert_array_equal(cells["connectivity"], np.arange(n))
    np.testing.assert_array_equal(cells["offsets"], np.arange(1, n + 1))
    np.testing.assert_array_equal(cells["types"], np.ones(n))  # VTK_VERTEX

    tv = root.find("UnstructuredGrid/FieldData/DataArray")
    assert tv.get("Name") == "TimeValue" and _decode_independently(tv)[0] == 0.25

    # The module's own reader agrees.
    p2, d2 = read_vtu(path)
    np.testing.assert_array_equal(p2[:, :2], pos)
    np.testing.assert_array_equal(d2["id"], data["id"])


def test_vtu_empty_and_bad_shapes(tmp_path: Path):
    write_vtu(tmp_path / "e.vtu", np.zeros((0, 2)), {"p": np.zeros(0)})
    p, d = read_vtu(tmp_path / "e.vtu")
    assert p.shape == (0, 3) and d["p"].shape == (0,)
    with pytest.raises(ValueError, match="positions"):
        write_vtu(tmp_path / "x.vtu", np.zeros((3, 4)))
    with pytest.raises(ValueError, match="point_data"):
        write_vtu(tmp_path / "x.vtu", np.zeros((3, 2)), {"p": np.zeros(4)})
    with pytest.raises(ValueError, match="point_data"):
        write_vtu(tmp_path / "x.vtu", np.zeros((3, 2)), {"v": np.zeros((3, 4))})
    assert not (tmp_path / "x.vtu").exists()


def test_vtu_with_external_reader(tmp_path: Path):
    pos, data = _sample(n=11)
    path = tmp_path / "ext.vtu"
    write_vtu(path, pos, data)
    if importlib.util.find_spec("vtk") is not None:
        import vtk
        from vtk.util.numpy_support import vtk_to_numpy

        r = vtk.vtkXMLUnstructuredGridReader()
        r.SetFileName(str(path))
        r.Update()
        grid = r.GetOutput()
        assert grid.GetNumberOfPoints() == 11 and grid.GetNumberOfCells() == 11
        np.testing.assert_array_equal(vtk_to_numpy(grid.GetPoints().GetData())[:, :2], pos)
        np.testing.assert_array_equal(vtk_to_numpy(grid.GetPointData().GetArray("pressure")), data["pressure"])
    elif importlib.util.find_spec("meshio") is not None:
        import meshio

        m = meshio.read(path)
        np.testing.assert_array_equal(m.points[:, :2], pos)
        np.testing.assert_array_equal(m.point_data["pressure"], data["pressure"])
        np.testing.assert_array_equal(m.point_data["id"], data["id"])
    else:
        pytest.skip("neither vtk nor meshio is installed")


def test_pvd_series_and_reopen(tmp_path: Path):
    d = tmp_path / "snap"
    s = PVDSeries(d, "particles")
    assert d.is_dir()
    times = [0.0, 0.1, 0.30000000000000004]
    for i, t in enumerate(times):
        write_vtu(d / f"particles_{i:06d}.vtu", np.zeros((1, 2)))
        s.add(t, f"particles_{i:06d}.vtu")
    s.add(0.4, d / "particles_000003.vtu")  # absolute path under the directory: stored relative
    root = ET.parse(d / "particles.pvd").getroot()
    assert root.get("type") == "Collection"
    ds = root.findall("Collection/DataSet")
    assert [float(e.get("timestep")) for e in ds] == times + [0.4]
    assert [e.get("file") for e in ds][-1] == "particles_000003.vtu"
    assert s.records == list(zip(times + [0.4], [f"particles_{i:06d}.vtu" for i in range(4)]))
    assert read_pvd(d / "particles.pvd") == s.records
    assert not [f for f in os.listdir(d) if f.endswith(".tmp")]

    # A restart keeps the entries (and exact times) and appends.
    r = PVDSeries.reopen(d, "particles")
    assert r.records == s.records
    r.add(0.5, "particles_000004.vtu")
    assert len(read_pvd(d / "particles.pvd")) == 5

    # A restart from an earlier checkpoint drops the later entries.
    r2 = PVDSeries(d, "particles", resume=True, until=0.1)
    assert [t for t, _ in r2.records] == [0.0, 0.1]
    # ... and so does adding a time that is not after the last one.
    r3 = PVDSeries.reopen(d, "particles")
    r3.add(0.3, "again.vtu")
    assert [t for t, _ in r3.records] == [0.0, 0.1, 0.3]

    # Without resume an existing series starts over.
    fresh = PVDSeries(d, "particles")
    assert fresh.records == []


def test_reopen_missing_pvd_is_empty(tmp_path: Path):
    assert PVDSeries.reopen(tmp_path, "none").records == []


def test_read_pvd_garbage(tmp_path: Path):
    (tmp_path / "g.pvd").write_text("<VTKFile><Collection><DataSet timestep='x' file='a'/></Collection></VTKFile>")
    with pytest.raises(ValueError, match="not a readable PVD"):
        read_pvd(tmp_path / "g.pvd")


# ---------------------------------------------------------------- time series


def _series():
    nt = 50
    t = np.arange(nt) * 0.01
    eta = np.sin(t[:, None] * np.arange(1, 4)[None, :])  # 3 gauges
    p = np.cos(t[:, None] * np.arange(1, 3)[None, :]) * 1e3  # 2 probes
    xp = 0.1 * t**2
    return t, eta, p, xp


def test_timeseries_roundtrip(tmp_path: Path):
    t, eta, p, xp = _series()
    nc, csvp = tmp_path / "probes.nc", tmp_path / "probes.csv"
    write_timeseries(
        nc, csvp, t,
        variables={"eta": (eta, "gauge"), "p": (p, "probe"), "paddle_x": xp},
        station_coords={"gauge_x": (("gauge",), [1.0, 1.5, 2.0], {"long_name": "gauge position"}),
                        "probe_x": (("probe",), [2.0, 4.0]), "probe_y": (("probe",), [0.0, 0.0])},
        attrs={"title": "test", "case": "wave_T1.5", "dx": 0.01, "shifting": True, "none": None,
               "eta": {"units": "m"}, "p": {"units": "Pa"}, "gauge_x": {"units": "m"}},
    )
    with xr.open_dataset(nc, engine="netcdf4") as ds:
        assert ds["eta"].dims == ("time", "gauge") and ds["p"].dims == ("time", "probe")
        assert ds["paddle_x"].dims == ("time",)
        np.testing.assert_array_equal(ds["time"].values, t)
        np.testing.assert_array_equal(ds["eta"].values, eta)
        np.testing.assert_array_equal(ds["p"].values, p)
        np.testing.assert_array_equal(ds["paddle_x"].values, xp)
        np.testing.assert_array_equal(ds["gauge_x"].values, [1.0, 1.5, 2.0])
        np.testing.assert_array_equal(ds["probe_y"].values, [0.0, 0.0])
        assert ds["eta"].attrs["units"] == "m" and ds["p"].attrs["units"] == "Pa"
        assert ds["time"].attrs["units"] == "s"
        assert ds["gauge_x"].attrs == {"long_name": "gauge position", "units": "m"}
        assert ds.attrs["title"] == "test" and ds.attrs["dx"] == 0.01 and ds.attrs["shifting"] == 1
        assert "none" not in ds.attrs

    with open(csvp, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", "eta_g0", "eta_g1", "eta_g2", "p_p0", "p_p1", "paddle_x"]
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (len(t), 7)
    np.testing.assert_array_equal(table[:, 0], t)
    np.testing.assert_array_equal(table[:, 1:4], eta)
    np.testing.assert_array_equal(table[:, 4:6], p)
    np.testing.assert_array_equal(table[:, 6], xp)
    assert sorted(os.listdir(tmp_path)) == ["probes.csv", "probes.nc"]


def test_timeseries_rewrite_and_skip(tmp_path: Path):
    t, eta, _, _ = _series()
    nc = tmp_path / "a.nc"
    write_timeseries(nc, None, t[:10], {"eta": (eta[:10], "gauge")})
    write_timeseries(nc, None, t, {"eta": (eta, "gauge")})  # grows during a run
    with xr.open_dataset(nc) as ds:
        assert ds.sizes["time"] == len(t)
    csvp = tmp_path / "only.csv"
    write_timeseries(None, csvp, t, {"eta": (eta, "gauge")})
    assert csvp.read_text().splitlines()[0] == "time,eta_g0,eta_g1,eta_g2"
    assert sorted(os.listdir(tmp_path)) == ["a.nc", "only.csv"]


def test_timeseries_nan_survives(tmp_path: Path):
    t = np.array([0.0, 0.1])
    eta = np.array([[0.1, np.nan], [0.2, 0.3]])  # a dry gauge reads NaN
    write_timeseries(tmp_path / "n.nc", tmp_path / "n.csv", t, {"eta": (eta, "gauge")})
    with xr.open_dataset(tmp_path / "n.nc") as ds:
        np.testing.assert_array_equal(ds["eta"].values, eta)
    table = np.loadtxt(tmp_path / "n.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 1:], eta)


@pytest.mark.parametrize(
    "variables, attrs, match",
    [
        ({"eta": np.zeros((5, 2))}, None, "station_dim"),
        ({"eta": (np.zeros(5), "gauge")}, None, "station_dim"),
        ({"eta": np.zeros(4)}, None, "time samples"),
        ({"eta": np.zeros(5)}, {"etaa": {"units": "m"}}, "name no variable"),
        ({"a_g0": np.zeros(5), "a": (np.zeros((5, 1)), "gauge")}, None, "clash"),
    ],
)
def test_timeseries_bad_input(tmp_path: Path, variables, attrs, match):
    with pytest.raises(ValueError, match=match):
        write_timeseries(tmp_path / "x.nc", tmp_path / "x.csv", np.arange(5.0), variables, attrs=attrs)
    assert os.listdir(tmp_path) == []  # nothing written, no temp files left
