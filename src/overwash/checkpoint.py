"""Restart checkpoints: the complete state of a Simulation in one HDF5 file.

A checkpoint holds everything the next step depends on, so that a run resumed from it is
identical bit for bit to one that never stopped:

- ``particles/``: every per-particle array (positions, velocities, pressure (the pressure
  solver's warm start), free-surface flags, div r, wall accelerations, ...);
- ``step/``: the arrays and scalars that the ISPH step declares persistent (ISPHStep.state:
  the effective viscosity, which sets the next time step, the last accelerations, the kept
  neighbour list's build state, the plates' added-mass state, ...), host copies of device
  arrays, so that a run checkpointed on one backend resumes on the other;
- ``solver/``: the pressure solver's iteration counters and the matrix its multigrid hierarchy
  was built from (the hierarchy is rebuilt from it on resume: pyamg's set-up is deterministic);
- ``sim/``: time, step, schedule counters, per-step statistics, removed particles;
- ``probes/``: the gauge and probe records so far;
- the case itself as TOML text (attribute ``case_toml``).

Files are ``checkpoints/checkpoint_<step>.h5``, written to a temporary name and renamed
(io/atomic.py), so a kill mid-write never leaves a half file under the real name. Every
dataset carries a Fletcher-32 checksum and the file a ``complete`` flag written last;
`newest_valid` skips a file that fails either (a damaged disk, a file truncated by hand).
"""
from __future__ import annotations

import dataclasses
import logging
import re
from pathlib import Path

import numpy as np

from .backends import assign, to_host

log = logging.getLogger("overwash")

FORMAT_VERSION = 1
PATTERN = re.compile(r"^checkpoint_(\d+)\.h5$")


class CheckpointError(RuntimeError):
    """No usable checkpoint (one line, names the run directory)."""


def checkpoint_dir(run_dir: Path) -> Path:
    return Path(run_dir) / "checkpoints"


def list_checkpoints(run_dir: Path) -> list[Path]:
    """Checkpoint files of a run, oldest first (temporary files of a killed write excluded)."""
    d = checkpoint_dir(run_dir)
    if not d.is_dir():
        return []
    found = [(int(m.group(1)), f) for f in d.iterdir() if (m := PATTERN.match(f.name))]
    return [f for _, f in sorted(found)]


def remove_stale_temporaries(run_dir: Path) -> None:
    """Delete temporary files of checkpoint writes that a kill interrupted (never read)."""
    d = checkpoint_dir(run_dir)
    if d.is_dir():
        for f in d.glob(".checkpoint_*.h5.*.tmp"):
            f.unlink(missing_ok=True)


def _object_state(obj) -> tuple[dict, dict]:
    """Every array and number of a plate's motion objects (PlateBody, PlateGroup): small host
    objects whose every field is state or a constant of the case."""
    arrays, scalars = {}, {}
    for k, v in vars(obj).items():
        if isinstance(v, np.ndarray):
            arrays[k] = v
        elif isinstance(v, (bool, int, float, np.integer, np.floating)):
            scalars[k] = v
    return arrays, scalars


def _plate_states(sim) -> list:
    """(checkpoint group, object) of each plate's motion state: "plate" for the first (the
    name of a one-plate case's), "plate_<i>" for the others, and "plate_group" (the stack's
    added mass) where there are several."""
    group = sim.step.plates
    if group is None:
        return []
    out = [("plate" if i == 0 else f"plate_{i}", b) for i, b in enumerate(group.bodies)]
    return out + ([("plate_group", group)] if len(group) > 1 else [])


def _write_group(g, arrays: dict) -> None:
    for k, v in arrays.items():
        v = np.asarray(v)
        if v.size == 0 or v.ndim == 0:
            g.create_dataset(k, data=v)
        else:
            g.create_dataset(k, data=v, chunks=True, fletcher32=True)


def _read_group(g) -> dict:
    return {k: g[k][()] for k in g}


def save(sim, reason: str = "interval") -> Path:
    """Write a checkpoint of `sim` atomically, then delete all but the newest kept ones."""
    import h5py

    from . import __version__
    from .io.atomic import atomic_path

    d = checkpoint_dir(sim.run_dir)
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"checkpoint_{sim.iteration:09d}.h5"
    p = sim.particles
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(format_version=FORMAT_VERSION, overwash_version=__version__,
                           t=sim.t, iteration=sim.iteration, reason=reason,
                           snapshot_count=sim.snapshot_count, case_toml=sim.case_toml,
                           n_fluid=p.n_fluid, n=p.n)
            part = {fl.name: to_host(getattr(p, fl.name)) for fl in dataclasses.fields(p)
                    if hasattr(getattr(p, fl.name), "shape")}
            _write_group(f.create_group("particles"), part)
            arrays, scalars = sim.step.state()
            g = f.create_group("step")
            _write_group(g, arrays)
            g.attrs.update(scalars)
            for name, obj in _plate_states(sim):
                # the plates' motion state (q, q', q'', added mass, ...) lives outside the step
                arrays, scalars = _object_state(obj)
                g = f.create_group(name)
                _write_group(g, arrays)
                g.attrs.update(scalars)
            _write_group(f.create_group("solver"), sim.step.solver.checkpoint_state())
            t, eta, pr, px = sim.probes.as_arrays()
            its, res = sim.probes.solve_arrays()
            _write_group(f.create_group("probes"), {"time": t, "eta": eta, "pressure": pr,
                                                    "paddle_x": px, "ppe_iterations": its,
                                                    "ppe_residual": res})
            _write_group(f.create_group("sim"), sim.state_arrays())
            f.attrs.update(sim.state_scalars())
            f.attrs["complete"] = 1  # last: a file without it was not finished
    kept = sim.case.output.checkpoints_kept
    for old in list_checkpoints(sim.run_dir)[:-kept]:
        old.unlink(missing_ok=True)
    return path


def read(path: Path) -> dict:
    """Read a whole checkpoint into memory; raises on a damaged or incomplete file."""
    import h5py

    with h5py.File(path, "r") as f:
        if int(f.attrs.get("complete", 0)) != 1:
            raise ValueError("incomplete (no 'complete' flag)")
        if int(f.attrs["format_version"]) != FORMAT_VERSION:
            raise ValueError(f"format version {f.attrs['format_version']}, expected {FORMAT_VERSION}")
        data = {"attrs": {k: (v.item() if isinstance(v, np.generic) else v)
                          for k, v in f.attrs.items()}}
        for name in ("particles", "step", "solver", "probes", "sim"):
            data[name] = _read_group(f[name])  # reading checks every dataset's checksum
        data["step_scalars"] = {k: (v.item() if isinstance(v, np.generic) else v)
                                for k, v in f["step"].attrs.items()}
        for name in f:
            if name.startswith("plate"):
                data[name] = _read_group(f[name])
                data[f"{name}_scalars"] = {k: (v.item() if isinstance(v, np.generic) else v)
                                           for k, v in f[name].attrs.items()}
    return data


def newest_valid(run_dir: Path) -> tuple[Path, dict]:
    """The newest checkpoint that reads back whole; damaged ones are skipped with a warning."""
    files = list_checkpoints(run_dir)
    if not files:
        raise CheckpointError(f"{run_dir}: no checkpoint in {checkpoint_dir(run_dir)}")
    for path in reversed(files):
        try:
            return path, read(path)
        except Exception as exc:  # noqa: BLE001 - any failure to read means: not usable
            msg = f"skipping damaged checkpoint {path.name}: {exc}".replace("\n", " ")
            log.warning(msg)
            print(f"warning: {msg}")
    raise CheckpointError(f"{run_dir}: none of the {len(files)} checkpoints can be read")


def restore(sim, data: dict) -> None:
    """Put the state of a checkpoint (from `read`) into a freshly built Simulation."""
    p = sim.particles
    a = data["attrs"]
    if int(a["n"]) != p.n or int(a["n_fluid"]) != p.n_fluid:
        raise CheckpointError(f"checkpoint has {a['n']} particles ({a['n_fluid']} fluid), the "
                              f"case builds {p.n} ({p.n_fluid}): not the same case")
    splits = data["sim"].get("splits")
    if sim.step.plates is not None and splits is not None and len(splits):
        sim.replay_splits(splits)  # the pieces first: the step's arrays below are the stack's
    for k, v in data["particles"].items():
        assign(p, k, v)
    sim.step.load_state(data["step"], data["step_scalars"])
    for name, obj in _plate_states(sim):
        if name not in data:
            raise CheckpointError(f"the checkpoint has no state for {name}, the case has it "
                                  "(not the same case)")
        for k, v in data[name].items():
            assign(obj, k, v)
        for k, v in data[f"{name}_scalars"].items():
            setattr(obj, k, v)
        obj._stepper = None  # rebuilt from the restored added mass
    sim.step.solver.restore_state(data["solver"])
    pr = data["probes"]
    sim.probes.time = [float(x) for x in pr["time"]]
    sim.probes.eta = list(np.asarray(pr["eta"]))
    sim.probes.pressure = list(np.asarray(pr["pressure"]))
    sim.probes.paddle_x = [float(x) for x in pr["paddle_x"]]
    # checkpoints written before the solve was recorded: -1 iterations, NaN residual
    n = len(sim.probes.time)
    sim.probes.ppe_iterations = [int(x) for x in pr.get("ppe_iterations", np.full(n, -1))]
    sim.probes.ppe_residual = [float(x) for x in pr.get("ppe_residual", np.full(n, np.nan))]
    sim.restore_state(a, data["sim"])
