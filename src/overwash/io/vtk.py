"""ParaView particle snapshots: VTU files (one per snapshot) and a PVD collection indexing them.

Each snapshot is an XML UnstructuredGrid whose cells are single vertices, so ParaView shows the
particles directly (no Glyph filter needed) and every point array can colour them. Data are
inline binary: per array a UInt64 byte count followed by the raw little-endian bytes, the two
base64-encoded *separately*, which is what VTK's own writer produces and its reader expects.
Inline (not appended) data keep the file valid XML, so tests can parse it with xml.etree.
"""
from __future__ import annotations

import base64
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .atomic import atomic_write_bytes

_VTK_VERTEX = 1
_HEADER = np.dtype("<u8")  # header_type="UInt64"
_HEADER_B64 = 4 * ((_HEADER.itemsize + 2) // 3)  # base64 length of one encoded header

# numpy kind/size -> VTK type name; narrower ints are widened to the 32-bit type.
_FLOATS = {4: "Float32", 8: "Float64"}
_SIGNED = {1: "Int32", 2: "Int32", 4: "Int32", 8: "Int64"}
_UNSIGNED = {1: "UInt8", 2: "UInt32", 4: "UInt32", 8: "UInt64"}
_NUMPY = {"Float32": "<f4", "Float64": "<f8", "Int32": "<i4", "Int64": "<i8",
          "UInt8": "u1", "UInt32": "<u4", "UInt64": "<u8"}


def _vtk_type(arr: np.ndarray) -> str:
    kind, size = arr.dtype.kind, arr.dtype.itemsize
    if kind == "b":
        return "UInt8"  # VTK has no bool array; 0/1 bytes colour fine in ParaView
    if kind == "f":
        return _FLOATS.get(size, "Float64")
    if kind == "i":
        return _SIGNED[size]
    if kind == "u":
        return _UNSIGNED[size]
    raise TypeError(f"cannot write an array of dtype {arr.dtype} to VTK")


def _encode(arr: np.ndarray, vtk_type: str) -> str:
    raw = np.ascontiguousarray(arr, dtype=_NUMPY[vtk_type]).tobytes()
    header = np.array([len(raw)], dtype=_HEADER).tobytes()
    return base64.b64encode(header).decode("ascii") + base64.b64encode(raw).decode("ascii")


def _decode(text: str, vtk_type: str) -> np.ndarray:
    text = "".join((text or "").split())
    nbytes = int(np.frombuffer(base64.b64decode(text[:_HEADER_B64]), dtype=_HEADER)[0])
    raw = base64.b64decode(text[_HEADER_B64:])
    if len(raw) != nbytes:
        raise ValueError(f"VTK data array holds {len(raw)} bytes, its header says {nbytes}")
    return np.frombuffer(raw, dtype=_NUMPY[vtk_type]).copy()


def _data_array(parent: ET.Element, arr: np.ndarray, name: str | None, ncomp: int) -> None:
    vtk_type = _vtk_type(arr)
    attrs = {"type": vtk_type}
    if name is not None:
        attrs["Name"] = name
    attrs.update({"NumberOfComponents": str(ncomp), "format": "binary"})
    ET.SubElement(parent, "DataArray", attrs).text = _encode(arr, vtk_type)


def _pad3(arr: np.ndarray) -> np.ndarray:
    # ParaView treats only 3-component arrays as vectors (glyphs, stream tracers): pad z = 0.
    if arr.shape[1] == 2:
        return np.column_stack([arr, np.zeros(len(arr), dtype=arr.dtype)])
    return arr


def write_vtu(path: str | os.PathLike, positions: np.ndarray,
              point_data: dict[str, np.ndarray] | None = None, time: float | None = None) -> None:
    """Write particles as a VTU file (atomically).

    Parameters
    ----------
    path : str or os.PathLike
        Destination ``.vtu`` file.
    positions : ndarray, shape (N, 2) or (N, 3)
        Particle positions; 2-D positions get z = 0.
    point_data : dict of str to ndarray, optional
        Per-particle arrays of shape (N,) (scalars) or (N, 2) / (N, 3) (vectors; 2-D vectors are
        padded with z = 0). Float arrays are written as Float64 (Float32 stays Float32), signed
        ints as Int32 / Int64, unsigned ints as UInt8 / UInt32 / UInt64 and bools as UInt8.
    time : float, optional
        Also store the time as a ``TimeValue`` field array, so a lone VTU knows its time.
    """
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ValueError(f"positions must have shape (N, 2) or (N, 3), got {pos.shape}")
    n = len(pos)
    root = ET.Element("VTKFile", {"type": "UnstructuredGrid", "version": "1.0",
                                  "byte_order": "LittleEndian", "header_type": "UInt64"})
    grid = ET.SubElement(root, "UnstructuredGrid")
    if time is not None:
        fd = ET.SubElement(grid, "FieldData")
        ET.SubElement(fd, "DataArray", {"type": "Float64", "Name": "TimeValue", "NumberOfTuples": "1",
                                        "format": "binary"}).text = _encode(np.array([time], float), "Float64")
    piece = ET.SubElement(grid, "Piece", {"NumberOfPoints": str(n), "NumberOfCells": str(n)})

    pd = ET.SubElement(piece, "PointData")
    for name, values in (point_data or {}).items():
        arr = np.asarray(values)
        if arr.shape[:1] != (n,) or arr.ndim > 2 or (arr.ndim == 2 and arr.shape[1] not in (2, 3)):
            raise ValueError(f"point_data[{name!r}] must have shape ({n},), ({n}, 2) or ({n}, 3), got {arr.shape}")
        if arr.ndim == 2:
            arr = _pad3(arr)
        _data_array(pd, arr, name, 1 if arr.ndim == 1 else 3)

    points = ET.SubElement(piece, "Points")
    _data_array(points, _pad3(pos), None, 3)

    cells = ET.SubElement(piece, "Cells")
    _data_array(cells, np.arange(n, dtype=np.int64), "connectivity", 1)
    _data_array(cells, np.arange(1, n + 1, dtype=np.int64), "offsets", 1)
    _data_array(cells, np.full(n, _VTK_VERTEX, dtype=np.uint8), "types", 1)

    ET.indent(root)
    atomic_write_bytes(path, ET.tostring(root, encoding="utf-8", xml_declaration=True))


def read_vtu(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read back a VTU written by :func:`write_vtu` (for tests and post-processing).

    Returns
    -------
    positions : ndarray, shape (N, 3)
    point_data : dict of str to ndarray
        Shape (N,) or (N, 3), in the file's VTK type (UInt8 for written bools).
    """
    root = ET.parse(path).getroot()
    if root.get("header_type") != "UInt64" or root.get("byte_order") != "LittleEndian":
        raise ValueError(f"{path}: only little-endian VTU files with UInt64 headers are supported")
    piece = root.find("UnstructuredGrid/Piece")
    n = int(piece.get("NumberOfPoints"))

    def arr(el: ET.Element) -> np.ndarray:
        a = _decode(el.text, el.get("type"))
        ncomp = int(el.get("NumberOfComponents", "1"))
        return a.reshape(n, ncomp) if ncomp > 1 else a

    positions = arr(piece.find("Points/DataArray"))
    point_data = {el.get("Name"): arr(el) for el in piece.findall("PointData/DataArray")}
    return positions, point_data


class PVDSeries:
    """A ParaView collection (``<name>.pvd``) of VTU snapshots, rewritten atomically on each add.

    Parameters
    ----------
    directory : str or os.PathLike
        Directory of the ``.pvd`` file (created if missing); VTU file names are stored relative
        to it, so the whole directory can be moved.
    name : str
        The collection is ``directory / f"{name}.pvd"``.
    resume : bool, default False
        Keep the datasets of an existing ``.pvd`` (a restarted run appends to the same series).
        If False an existing file is replaced at the first :meth:`add`.
    until : float, optional
        With ``resume``: drop kept datasets later than this time (those after the checkpoint
        a run restarts from, which it will write again).
    """

    def __init__(self, directory: str | os.PathLike, name: str, *, resume: bool = False,
                 until: float | None = None) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / f"{name}.pvd"
        self._records: list[tuple[float, str]] = []
        if resume and self.path.exists():
            self._records = read_pvd(self.path)
            if until is not None:
                self._records = [r for r in self._records if r[0] <= until]

    @classmethod
    def reopen(cls, directory: str | os.PathLike, name: str, until: float | None = None) -> "PVDSeries":
        """Open an existing series and keep its datasets (see the class parameters)."""
        return cls(directory, name, resume=True, until=until)

    @property
    def records(self) -> list[tuple[float, str]]:
        """(time, file name relative to the directory) of every dataset, in time order."""
        return list(self._records)

    def add(self, time: float, vtu_filename: str | os.PathLike) -> None:
        """Append a dataset and rewrite the ``.pvd``.

        A time not after the last one drops the datasets at or after it first: after a restart
        from an earlier state the new snapshots supersede the old ones instead of duplicating
        their times (which ParaView would show as a jumping animation).
        """
        time = float(time)
        fname = Path(vtu_filename)
        if fname.is_absolute():
            try:
                fname = fname.relative_to(self.directory.resolve())
            except ValueError:
                pass  # outside the directory: keep the absolute path
        self._records = [r for r in self._records if r[0] < time]
        self._records.append((time, fname.as_posix()))
        self._write()

    def _write(self) -> None:
        root = ET.Element("VTKFile", {"type": "Collection", "version": "0.1", "byte_order": "LittleEndian"})
        coll = ET.SubElement(root, "Collection")
        for t, f in self._records:
            # repr(float) round-trips exactly, so a reopened series has bit-identical times.
            ET.SubElement(coll, "DataSet", {"timestep": repr(t), "group": "", "part": "0", "file": f})
        ET.indent(root)
        atomic_write_bytes(self.path, ET.tostring(root, encoding="utf-8", xml_declaration=True))


def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """(timestep, file) of each DataSet of a ``.pvd`` file, sorted by time."""
    try:
        root = ET.parse(path).getroot()
        records = [(float(ds.get("timestep")), ds.get("file")) for ds in root.iter("DataSet")]
    except (ET.ParseError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable PVD collection: {exc}") from None
    return sorted(records, key=lambda r: r[0])
