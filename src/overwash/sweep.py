"""Parameter sweeps: one base case expanded over parameter lists, each member a normal run
directory, run on Dask (a LocalCluster, or any scheduler: one started by dask-jobqueue on
Slurm/PBS, or by hand).

A sweep file (TOML):

    name = "periods"
    base = "../cases/default.toml"          # relative to the sweep file
    combine = "product"                     # or "zip": the i-th values of each list together
    [parameters]                            # dotted case keys, as for `overwash run` overrides
    "geometry.paddle.period" = [0.8, 1.0]
    "geometry.paddle.stroke" = [0.02, 0.04]
    [set]                                   # optional: the same value for every member
    "time.end_time" = 2.0

Member k runs in OUT/<name>_<k:03d>. Running the sweep again skips finished members (and
members stopped by a guard: their result would be the same), resumes members that have a
checkpoint and starts the others afresh, so a killed sweep finishes only what was left. A
summary table, OUT/summary.nc and OUT/summary.csv, has one row per member: its parameters, its
state and exit status, and its key results (final time, steps, wall time, removed particles,
and per gauge the wave amplitude over the last two periods of a sinusoidal paddle, the largest
and smallest elevation).
"""
from __future__ import annotations

import itertools
import json
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

COMBINE = ("product", "zip")
SWEEP_KEYS = {"name", "description", "base", "combine", "parameters", "set"}


class SweepError(ValueError):
    """A sweep file that cannot be run; str() is one line naming the field."""


@dataclass
class Member:
    index: int
    name: str
    values: dict[str, Any]  # the swept parameters of this member
    case_toml: str  # the resolved case


@dataclass
class Sweep:
    name: str
    path: Path
    parameters: dict[str, list]
    members: list[Member]


def _err(path, msg: str) -> SweepError:
    return SweepError(f"{path}: {msg}".replace("\n", " "))


def load_sweep(path: str | Path) -> Sweep:
    """Read and expand a sweep file; every member's case is validated before anything runs."""
    from .case import CaseError, load_case
    from .case.toml_out import dumps_toml

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise _err(path, f"cannot read sweep file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise _err(path, "sweep file is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise _err(path, f"TOML syntax error: {exc}") from None
    for k in data:
        if k not in SWEEP_KEYS:
            raise _err(path, f"{k}: unknown key (expected one of {', '.join(sorted(SWEEP_KEYS))})")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\") or name.startswith("."):
        raise _err(path, f"name: must be a non-empty file name, got {name!r}")
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise _err(path, "base: missing required key (the base case file)")
    base_path = (path.parent / base) if not Path(base).is_absolute() else Path(base)
    combine = data.get("combine", "product")
    if combine not in COMBINE:
        raise _err(path, f"combine: must be 'product' or 'zip', got {combine!r}")
    params = data.get("parameters")
    if not isinstance(params, dict) or not params:
        raise _err(path, "parameters: empty sweep (give at least one key with a list of values)")
    for key, values in params.items():
        if not isinstance(values, list) or not values:
            raise _err(path, f"parameters.{key}: must be a non-empty list of values, got {values!r}")
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        raise _err(path, f"set: must be a table of dotted keys, got {fixed!r}")
    overlap = sorted(set(fixed) & set(params))
    if overlap:
        raise _err(path, f"set.{overlap[0]}: also swept in [parameters]")
    keys = list(params)
    if combine == "zip":
        lengths = {len(params[k]) for k in keys}
        if len(lengths) != 1:
            raise _err(path, "parameters: combine = 'zip' needs lists of one length, got "
                       + ", ".join(f"{k}: {len(params[k])}" for k in keys))
        combos = list(zip(*(params[k] for k in keys)))
    else:
        combos = list(itertools.product(*(params[k] for k in keys)))
    try:
        load_case(base_path)
    except CaseError as exc:
        raise _err(path, f"base: {exc}") from None
    members = []
    for i, combo in enumerate(combos):
        values = dict(zip(keys, combo))
        try:
            case = load_case(base_path, overrides={**fixed, **values})
        except CaseError as exc:
            # name the member and the sweep's field rather than the base file
            detail = str(exc).split(": ", 1)[1] if ": " in str(exc) else str(exc)
            field = next((k for k in (*values, *fixed) if detail.startswith(k + ":")), None)
            where = (f"parameters.{field}" if field in values else f"set.{field}") if field else "base"
            if field:
                detail = detail[len(field) + 1:].strip()
            raise _err(path, f"{where}: member {i} ({_label(values)}): {detail}") from None
        members.append(Member(i, f"{name}_{i:03d}", values,
                              dumps_toml(case.model_dump(mode="json"))))
    return Sweep(name, path, params, members)


def _label(values: dict) -> str:
    return ", ".join(f"{k} = {v}" for k, v in values.items())


# -- one member (runs on a Dask worker) -----------------------------------------------------
def member_state(run_dir: Path, end_time: float) -> str:
    """'finished', 'stopped' (a guard: rerunning gives the same), 'resume' or 'new'."""
    from .checkpoint import list_checkpoints

    st_file = run_dir / "status.json"
    if st_file.is_file():
        try:
            st = json.loads(st_file.read_text())
        except ValueError:
            st = {}
        if st.get("state") == "finished" and st.get("t", 0.0) >= end_time - 1e-12:
            return "finished"
        if st.get("state") == "stopped":
            return "stopped"
    return "resume" if list_checkpoints(run_dir) else "new"


def run_member(case_toml: str, run_dir: str) -> dict:
    """Run, resume or skip one member; returns its row of the summary table."""
    from .case import loads_case
    from .simulation import RunStopped, Simulation

    run_dir = Path(run_dir)
    case = loads_case(case_toml, base_dir=run_dir, source=str(run_dir / "case.toml"))
    action = member_state(run_dir, case.time.end_time)
    if action in ("new", "resume"):
        try:
            if action == "resume":
                sim = Simulation.resume(run_dir, progress=False)
            else:
                sim = Simulation(case, run_dir, progress=False)
            sim.run()
        except RunStopped:
            pass  # recorded in status.json; the summary reports it
    return {"action": action, **member_results(run_dir, case)}


def member_results(run_dir: Path, case) -> dict:
    st = {}
    if (run_dir / "status.json").is_file():
        st = json.loads((run_dir / "status.json").read_text())
    row: dict[str, Any] = {"state": st.get("state", "not run"),
                           "exit_code": st.get("exit_code") if st.get("exit_code") is not None else -1,
                           "t_end": st.get("t", math.nan), "steps": st.get("steps", 0),
                           "removed_particles": st.get("guards", {}).get("removed_particles", 0)}
    ng = len(case.output.gauges)
    amp, hi, lo = [math.nan] * ng, [math.nan] * ng, [math.nan] * ng
    nc = run_dir / "timeseries.nc"
    if nc.is_file() and ng:
        import xarray as xr

        from .analysis import crest_to_trough_amplitude

        with xr.open_dataset(nc) as ds:
            t, eta = ds["time"].values, ds["eta"].values
        pd = case.geometry.paddle
        for g in range(ng):
            hi[g], lo[g] = float(np.nanmax(eta[:, g])), float(np.nanmin(eta[:, g]))
            if pd is not None and pd.motion == "sinusoidal" and len(t) and t[-1] >= 3 * pd.period:
                try:
                    amp[g] = float(crest_to_trough_amplitude(t, eta[:, g], pd.period,
                                                             t[-1] - 2 * pd.period, t[-1]))
                except ValueError:
                    pass
    row.update({"amplitude": amp, "eta_max": hi, "eta_min": lo})
    return row


# -- the sweep ------------------------------------------------------------------------------
def _check_member_dir(member: Member, run_dir: Path) -> None:
    """A member directory from an earlier run of the sweep must hold the same case."""
    f = run_dir / "case.toml"
    if f.is_file() and f.read_text() != member.case_toml:
        raise SweepError(f"{run_dir}: holds a different case than member {member.index} "
                         f"({_label(member.values)}) of this sweep; use another --out")


def run_sweep(sweep: Sweep, out: Path, scheduler: str | None = None, workers: int | None = None,
              threads_per_member: int = 1, log=print) -> Path:
    """Run every member on Dask; write out/summary.nc and out/summary.csv; return out."""
    from distributed import Client, LocalCluster, as_completed

    from .io.atomic import atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for m in sweep.members:
        _check_member_dir(m, out / m.name)
    atomic_write_text(out / "sweep.toml", sweep.path.read_text())
    todo, done = [], {}
    for m in sweep.members:
        d = out / m.name
        state = member_state(d, _end_time(m))
        if state in ("finished", "stopped"):
            from .case import loads_case

            done[m.index] = {"action": "skipped", **member_results(d, loads_case(m.case_toml))}
        else:
            todo.append(m)
    log(f"sweep {sweep.name}: {len(sweep.members)} members, {len(done)} done, "
        f"{len(todo)} to run -> {out}")
    _write_summary(sweep, out, done)
    if todo:
        cluster = None
        if scheduler is None:
            # numba's threads per member: the worker processes inherit the environment
            saved = os.environ.get("NUMBA_NUM_THREADS")
            os.environ["NUMBA_NUM_THREADS"] = str(threads_per_member)
            n = workers or max(1, (os.cpu_count() or 1) // threads_per_member)
            try:
                cluster = LocalCluster(n_workers=min(n, len(todo)), threads_per_worker=1,
                                       processes=True, dashboard_address=None)
            finally:
                if saved is None:
                    os.environ.pop("NUMBA_NUM_THREADS", None)
                else:
                    os.environ["NUMBA_NUM_THREADS"] = saved
        client = Client(scheduler if scheduler is not None else cluster)
        try:
            futures = {client.submit(run_member, m.case_toml, str(out / m.name), key=f"{m.name}-{os.getpid()}",
                                     pure=False): m for m in todo}
            for fut in as_completed(futures):
                m = futures[fut]
                done[m.index] = fut.result()
                r = done[m.index]
                log(f"  {m.name} ({_label(m.values)}): {r['action']} -> {r['state']}, "
                    f"t = {r['t_end']:.4g} s")
                _write_summary(sweep, out, done)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return out


def _end_time(m: Member) -> float:
    return tomllib.loads(m.case_toml)["time"]["end_time"]


def _write_summary(sweep: Sweep, out: Path, done: dict[int, dict]) -> None:
    """summary.nc and summary.csv: one row per member, NaN / 'pending' where not run yet."""
    import xarray as xr

    from .io.atomic import atomic_path, atomic_write_text

    n = len(sweep.members)
    ng = max((len(r["amplitude"]) for r in done.values()), default=0)
    rows = [done.get(m.index) for m in sweep.members]
    ds = xr.Dataset(coords={"member": np.arange(n)})
    ds["member_name"] = ("member", np.array([m.name for m in sweep.members], dtype=object))
    for key in sweep.parameters:
        vals = [m.values[key] for m in sweep.members]
        arr = np.array(vals, dtype=float if all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                for v in vals) else object)
        ds[key] = ("member", arr if arr.dtype != object else arr.astype(str).astype(object))
    ds["state"] = ("member", np.array([r["state"] if r else "pending" for r in rows], dtype=object))
    ds["exit_code"] = ("member", np.array([r["exit_code"] if r else -1 for r in rows], dtype=np.int32))
    for k in ("t_end", "steps", "removed_particles"):
        ds[k] = ("member", np.array([r[k] if r else np.nan for r in rows], dtype=float))
    for k in ("amplitude", "eta_max", "eta_min"):
        a = np.full((n, ng), np.nan)
        for i, r in enumerate(rows):
            if r:
                a[i, :len(r[k])] = r[k]
        ds[k] = (("member", "gauge"), a, {"units": "m"})
    ds["t_end"].attrs["units"] = "s"
    ds.attrs["sweep"] = sweep.name
    with atomic_path(out / "summary.nc") as tmp:
        ds.to_netcdf(tmp, engine="netcdf4")
    cols = ["member", "name", *sweep.parameters, "state", "exit_code", "t_end", "steps",
            "removed_particles"]
    cols += [f"{k}_g{g}" for k in ("amplitude", "eta_max", "eta_min") for g in range(ng)]
    lines = [",".join(cols)]
    for i, m in enumerate(sweep.members):
        r = rows[i]
        vals = [str(i), m.name, *(str(m.values[k]) for k in sweep.parameters)]
        vals += [r["state"] if r else "pending", str(r["exit_code"] if r else -1)]
        vals += [repr(float(r["t_end"])) if r else "nan"]
        vals += [str(int(r[k])) if r else "" for k in ("steps", "removed_particles")]
        for k in ("amplitude", "eta_max", "eta_min"):
            for g in range(ng):
                vals.append(repr(float(ds[k].values[i, g])))
        lines.append(",".join(vals))
    atomic_write_text(out / "summary.csv", "\n".join(lines) + "\n")
