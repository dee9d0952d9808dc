"""Gauge and probe time series: one NetCDF file (self-describing, for analysis) and one CSV
(for a spreadsheet or a quick plot), written from the same arrays so they cannot disagree.

Example
-------
>>> write_timeseries(
...     "probes.nc", "probes.csv", t,
...     variables={"eta": (eta, "gauge"), "pressure": (p, "probe"), "paddle_x": xp},
...     station_coords={"gauge_x": (("gauge",), xg),
...                     "probe_x": (("probe",), xp_probe), "probe_y": (("probe",), yp_probe)},
...     attrs={"title": "wave_T1.5", "eta": {"units": "m"}, "pressure": {"units": "Pa"},
...            "gauge_x": {"units": "m"}},
... )

gives NetCDF variables ``eta(time, gauge)``, ``pressure(time, probe)``, ``paddle_x(time)`` and
CSV columns ``time,eta_g0,eta_g1,...,pressure_p0,pressure_p1,paddle_x``.
"""
from __future__ import annotations

import io
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from .atomic import atomic_path, atomic_write_text

Variable = np.ndarray | tuple[np.ndarray, str | None]


def _split(name: str, spec: Variable, nt: int) -> tuple[np.ndarray, str | None]:
    arr, dim = spec if isinstance(spec, tuple) else (spec, None)
    arr = np.asarray(arr)
    if arr.ndim == 1 and dim is None:
        pass
    elif arr.ndim == 2 and isinstance(dim, str) and dim:
        pass
    else:
        raise ValueError(f"variable {name!r}: give an array (nt,) or a tuple (array (nt, nstation), "
                         f"station_dim); got shape {arr.shape} with dim {dim!r}")
    if arr.shape[0] != nt:
        raise ValueError(f"variable {name!r} has {arr.shape[0]} time samples, time has {nt}")
    return arr, dim


def _netcdf_attr(value: Any) -> Any:
    # netCDF attributes are strings, numbers or 1-D numeric arrays: store the rest as text.
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (str, int, float, np.integer, np.floating, np.ndarray)):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
        return np.asarray(value)
    return str(value)


def _clean(attrs: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _netcdf_attr(v) for k, v in attrs.items() if v is not None}


def _csv_number(v: Any) -> str:
    # repr of a Python float is the shortest string that round-trips exactly.
    return repr(float(v)) if np.issubdtype(type(v), np.floating) else str(v)


def write_timeseries(
    path_nc: str | os.PathLike | None,
    path_csv: str | os.PathLike | None,
    time: np.ndarray,
    variables: Mapping[str, Variable],
    station_coords: Mapping[str, tuple] | None = None,
    attrs: Mapping[str, Any] | None = None,
) -> xr.Dataset:
    """Write sampled time series to NetCDF and CSV, both atomically.

    Parameters
    ----------
    path_nc, path_csv : str or os.PathLike or None
        Destinations; None skips that file. Each is replaced whole, so calling this again
        with longer arrays during a run is safe for anyone reading the files meanwhile.
    time : ndarray, shape (nt,)
        Sample times [s]; the ``time`` dimension and coordinate.
    variables : mapping of str to ndarray or (ndarray, str)
        ``name -> array (nt,)`` for a single series (dims ``("time",)``), or
        ``name -> (array (nt, nstation), station_dim)`` for one series per station (dims
        ``("time", station_dim)``), e.g. ``{"eta": (eta, "gauge"), "pressure": (p, "probe")}``.
    station_coords : mapping of str to tuple, optional
        Extra coordinates in xarray's tuple form ``name -> (dims, values[, attrs])``, e.g.
        ``{"gauge_x": (("gauge",), xs)}``. They go to the NetCDF file only.
    attrs : mapping, optional
        Entries whose value is a dict and whose key names a variable or coordinate (``time``
        included) become that variable's attributes, e.g. ``{"eta": {"units": "m"}}``; all
        other entries are global attributes. ``time`` gets ``units = "s"`` unless given.
        Bools are stored as 0/1, other non-numeric values as text, None values are dropped.

    Returns
    -------
    xarray.Dataset
        The dataset that was written.

    Notes
    -----
    CSV columns are ``time``, then per variable either ``name`` (1-D) or ``name_<s><i>`` for
    station ``i`` where ``<s>`` is the first letter of its station dimension (``eta_g0``,
    ``pressure_p3``), in the order the variables were given.
    """
    t = np.asarray(time, dtype=np.float64)
    if t.ndim != 1:
        raise ValueError(f"time must be 1-D, got shape {t.shape}")
    nt = len(t)
    parsed = {name: _split(name, spec, nt) for name, spec in variables.items()}
    coords_in = dict(station_coords or {})
    names = {"time", *parsed, *coords_in}
    attrs = dict(attrs or {})
    var_attrs = {k: attrs.pop(k) for k in list(attrs) if isinstance(attrs[k], Mapping) and k in names}
    unknown = [k for k, v in attrs.items() if isinstance(v, Mapping)]
    if unknown:
        raise ValueError(f"attrs {unknown} are dicts but name no variable or coordinate")

    coords: dict[str, Any] = {"time": ("time", t, _clean({"units": "s", **var_attrs.get("time", {})}))}
    for name, spec in coords_in.items():
        dims, values, *extra = spec
        coords[name] = (dims, np.asarray(values), _clean({**(extra[0] if extra else {}), **var_attrs.get(name, {})}))
    data_vars = {
        name: (("time",) if dim is None else ("time", dim), arr, _clean(var_attrs.get(name, {})))
        for name, (arr, dim) in parsed.items()
    }
    ds = xr.Dataset(data_vars, coords=coords, attrs=_clean(attrs))

    # Build the CSV text before writing anything, so a bad call (clashing columns) leaves
    # both files as they were.
    csv_text = _csv_text(t, parsed) if path_csv is not None else None
    if path_nc is not None:
        with atomic_path(path_nc) as tmp:
            ds.to_netcdf(tmp, engine="netcdf4", mode="w")
    if csv_text is not None:
        atomic_write_text(path_csv, csv_text)
    return ds


def _csv_text(t: np.ndarray, parsed: dict[str, tuple[np.ndarray, str | None]]) -> str:
    header = ["time"]
    columns = [t]
    for name, (arr, dim) in parsed.items():
        if dim is None:
            header.append(name)
            columns.append(arr)
        else:
            for i in range(arr.shape[1]):
                header.append(f"{name}_{dim[0]}{i}")
                columns.append(arr[:, i])
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise ValueError(f"CSV column names clash: {dup}; rename a variable")
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    for row in zip(*columns):
        buf.write(",".join(_csv_number(v) for v in row) + "\n")
    return buf.getvalue()
