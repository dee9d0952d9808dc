"""The Simulation owns the time loop, the probes, the writers, the guards and the checkpoints.

    sim = Simulation(case, run_dir)
    sim.run()
    sim = Simulation.resume(run_dir)     # from the newest valid checkpoint
    sim.run()

Each pass: choose dt (adaptive limits, or fixed), advance the ISPH step, then let the guards
and every scheduled action (probes, snapshots, time-series flush, checkpoint) look at the new
state. A guard that trips stops the run with a one-line diagnostic and leaves all output
written before it intact; checkpoints are written only right after the guards passed, so the
last one is always good. SIGTERM and SIGINT finish the current step, write a checkpoint and the
time series, and stop with exit status 143 or 130.
"""
from __future__ import annotations

import json
import logging
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from . import checkpoint as ckpt
from .bodies.paddle import PaddleMotion
from .bodies.plate_log import PlateLog
from .case.schema import Case
from .case.toml_out import dumps_toml
from .geometry import build_particles, still_level
from .guards import (EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_DT_COLLAPSED, EXIT_ESCAPED, EXIT_INTERNAL,
                     EXIT_OK, EXIT_SIGINT, EXIT_SIGTERM, Guards, RunStopped)
from .io.atomic import atomic_write_text
from .io.timeseries import write_timeseries
from .io.vtk import PVDSeries, write_vtu
from .isph.ppe import PressureSolveError
from .isph.timestep import (LOW_VISCOSITY, SAFE_GRAVITY_WAVE_NUMBER,
                             UNSTABLE_GRAVITY_WAVE_NUMBER, gravity_wave_limit)
from .isph.step import ISPHStep
from .probes import Probes
from .schedules import TimeInterval

log = logging.getLogger("overwash")

__all__ = ["EXIT_OK", "EXIT_BAD_INPUT", "EXIT_DIVERGED", "EXIT_ESCAPED", "EXIT_DT_COLLAPSED",
           "EXIT_SIGINT", "EXIT_SIGTERM", "RunStopped", "RunSummary", "Simulation", "new_run_dir"]
SIGNAL_EXIT = {signal.SIGINT: EXIT_SIGINT, signal.SIGTERM: EXIT_SIGTERM}


@dataclass
class RunSummary:
    steps: int
    time: float
    wall_time: float
    particle_steps_per_s: float
    mean_dt: float
    mean_iterations: float
    run_dir: Path


def new_run_dir(base: Path, name: str) -> Path:
    d = base / name
    k = 1
    while d.exists():
        d = base / f"{name}-{k}"
        k += 1
    return d


class Simulation:
    def __init__(self, case: Case, run_dir: Path | str, progress: bool = True,
                 escape_fraction: float | None = None, _resume: dict | None = None):
        self.case = case
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.progress = progress
        self.particles = build_particles(case)
        pd = case.geometry.paddle
        self.paddle = PaddleMotion(pd) if pd is not None else None
        self.step = ISPHStep(case, self.particles, self.paddle)
        self.still_level = still_level(case)
        self.probes = Probes(case, self.still_level)
        # one log per plate: plate.nc, or plate_<i>.nc for geometry.plate[i] where there are
        # several or a plate may break (its pieces get the next numbers); the logs of plates
        # that broke are kept to be written
        bodies = self.step.plates.bodies if self.step.plates is not None else []
        self.plate_logs = [PlateLog(case, b, self.still_level) for b in bodies]
        breakable = any(p.fracture_strength is not None for p in case.geometry.plates)
        self.plate_log_names = (["plate"] if len(bodies) == 1 and not breakable
                                else [f"plate_{i}" for i in range(len(bodies))])
        self._broken_logs: list[tuple[str, PlateLog]] = []
        self._split_rows: list[tuple] = []
        self.guards = Guards(case, self.particles)
        if escape_fraction is not None:
            self.guards.escape_fraction = escape_fraction
        self.t = 0.0
        self.iteration = 0
        self.snapshot_count = 0
        self.state = "running"
        o = case.output
        self._probe_schedule = TimeInterval(o.probe_interval)
        self._snapshot_schedule = TimeInterval(o.snapshot_interval)
        self._checkpoint_schedule = (TimeInterval(o.checkpoint_interval)
                                     if o.checkpoint_interval is not None else None)
        self._iters: list[int] = []
        self._dts: list[float] = []
        self._last_checkpoint: tuple[int, float, str] | None = None
        self._signal: int | None = None
        self._setup_logging()
        self.case_toml = dumps_toml(case.model_dump(mode="json"))
        atomic_write_text(self.run_dir / "case.toml", self.case_toml)
        p = self.particles
        if _resume is None:
            # a fresh run into an old run directory: its checkpoints are not this run's
            for f in ckpt.list_checkpoints(self.run_dir):
                f.unlink()
        else:
            paddle_speed = self.step._paddle_speed_max  # for this case's (maybe later) end time
            ckpt.restore(self, _resume)
            self.step._paddle_speed_max = max(paddle_speed, self.step._paddle_speed_max)
        self._pvd = None
        if o.snapshots:
            self._pvd = PVDSeries(self.run_dir / "snapshots", "particles",
                                  resume=_resume is not None, until=self.t)
            if _resume is not None:
                self._drop_snapshots_after_checkpoint()
        if _resume is None:
            log.info("overwash %s: case %s, dx = %g m, h = %g m, %d particles (%d fluid, %d "
                     "boundary)", __version__, case.name, case.resolution.dx, case.h, p.n,
                     p.n_fluid, p.n - p.n_fluid)
            self._warn_low_viscosity_step()

    def _warn_low_viscosity_step(self):
        """Say at the start, rather than let a user find out, when a low-viscosity run without
        the well-balanced pressure solve may exceed the step at which water at rest was found
        unstable that way (timestep.py)."""
        c, t = self.case, self.case.time
        if (c.solver.well_balanced or c.fluid.viscosity >= LOW_VISCOSITY
                or t.gravity_wave_number is not None):
            return
        H = self.step.water_height
        unstable = gravity_wave_limit(c.h, c.fluid.gravity, H, UNSTABLE_GRAVITY_WAVE_NUMBER)
        safe = gravity_wave_limit(c.h, c.fluid.gravity, H, SAFE_GRAVITY_WAVE_NUMBER)
        cap = t.fixed_dt if t.fixed_dt is not None else t.max_dt
        if cap > unstable:
            log.warning("fluid.viscosity = %g with a time step of up to %.3g s: water at rest "
                        "at this viscosity was unstable above %.3g s (%g h / sqrt(g H), H = "
                        "%.3g m); set solver.well_balanced = true, or time.gravity_wave_number = "
                        "%g (or time.max_dt = %.3g); docs/numerics.md", c.fluid.viscosity, cap, unstable,
                        UNSTABLE_GRAVITY_WAVE_NUMBER, H, SAFE_GRAVITY_WAVE_NUMBER, safe)

    @classmethod
    def resume(cls, run_dir: Path | str, end_time: float | None = None,
               progress: bool = True, overrides: dict | None = None) -> "Simulation":
        """Continue a run from its newest valid checkpoint (optionally to a new end time).
        overrides: dotted case settings to change for the continued run, validated as a case
        file's (CaseError), e.g. {"solver.tolerance": 1e-4} for a benchmark; they are applied
        before the run is built, so settings read only at set-up take effect too. Settings
        that change the particle set (resolution, geometry) do not fit the checkpoint."""
        from .case.loader import loads_case

        run_dir = Path(run_dir)
        path, data = ckpt.newest_valid(run_dir)
        t_ckpt = float(data["attrs"]["t"])
        if end_time is not None and end_time < t_ckpt - 1e-12:
            # checked before anything in the run directory is touched (case.toml, snapshots)
            raise ckpt.CheckpointError(f"--end-time: {end_time:g} s is before the newest "
                                       f"checkpoint {path.name} (t = {t_ckpt:.6g} s)")
        changes = dict(overrides or {})
        if end_time is not None:
            changes["time.end_time"] = end_time
        case = loads_case(data["attrs"]["case_toml"], base_dir=run_dir, overrides=changes,
                          source=f"{path}: case")
        sim = cls(case, run_dir, progress=progress, _resume=data)
        ckpt.remove_stale_temporaries(run_dir)
        sim._last_checkpoint = (sim.iteration, sim.t, path.name)
        log.info("resumed from %s at t = %.6g s, step %d (end time %g s)", path.name, sim.t,
                 sim.iteration, case.time.end_time)
        return sim

    def _setup_logging(self):
        log.setLevel(logging.INFO)
        for hd in list(log.handlers):
            if getattr(hd, "_overwash_run", False):
                log.removeHandler(hd)
                hd.close()
        fh = logging.FileHandler(self.run_dir / "run.log")  # appends: a resumed run goes on
        fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        fh._overwash_run = True
        log.addHandler(fh)

    # -- plates and their breakup ----------------------------------------------------------
    def _all_plate_logs(self):
        return self._broken_logs + list(zip(self.plate_log_names, self.plate_logs))

    def _pieces_logged(self, split) -> None:
        """Logs for the two pieces of a split (step.splits row): the first piece takes the
        broken plate's place in the stack, the second goes to its end."""
        t, i, s_b, s_max, sig, x, y = split
        i = int(i)
        bodies = self.step.plates.bodies
        n = len(self._broken_logs) + len(self.plate_logs)
        self._broken_logs.append((self.plate_log_names[i], self.plate_logs[i]))
        parent = self.plate_log_names[i]
        self.plate_logs[i] = PlateLog(self.case, bodies[i], self.still_level)
        self.plate_log_names[i] = f"plate_{n}"
        # the logs mirror the stack as it was after the splits logged so far: this split's
        # second piece is the next one past them
        self.plate_logs.append(PlateLog(self.case, bodies[len(self.plate_logs)], self.still_level))
        self.plate_log_names.append(f"plate_{n + 1}")
        log.info("t = %.4f s: %s broke at s = %+.4f m (x = %.4f m), bending stress %.4g Pa: "
                 "pieces %s and %s", t, parent, s_b, x, sig, f"plate_{n}", f"plate_{n + 1}")
        self._split_rows.append((t, parent, s_b, s_max, sig, x, y, f"plate_{n}", f"plate_{n + 1}"))

    def replay_splits(self, splits: np.ndarray) -> None:
        """A resumed run: make the checkpoint's splits again (the pieces and their logs; their
        state comes from the checkpoint)."""
        for row in np.asarray(splits, dtype=float).reshape(-1, 7):
            self.step.split_plate(int(row[1]), float(row[2]), float(row[0]))
            self.step.splits.append(tuple(float(v) for v in row))
            self._pieces_logged(row)

    def _write_splits(self) -> None:
        lines = ["time,plate,s,s_max_stress,stress,x,y,piece_1,piece_2"]
        lines += [f"{t:.9g},{p},{s_b:.9g},{s_m:.9g},{sig:.9g},{x:.9g},{y:.9g},{a},{b}"
                  for t, p, s_b, s_m, sig, x, y, a, b in self._split_rows]
        atomic_write_text(self.run_dir / "splits.csv", "\n".join(lines) + "\n")

    # -- checkpoint state -------------------------------------------------------------------
    def state_arrays(self) -> dict:
        extra = {f"{name}_records": lg.as_array() for name, lg in self._all_plate_logs()}
        if self.step.plates is not None:
            extra["splits"] = np.asarray(self.step.splits, dtype=float).reshape(-1, 7)
        return {**extra, "iterations": np.asarray(self._iters, dtype=np.int64),
                "dts": np.asarray(self._dts, dtype=np.float64),
                "removed": self.guards.removed, "frozen_pos": self.guards.frozen_pos}

    def state_scalars(self) -> dict:
        return {"probe_actuations": self._probe_schedule.actuations,
                "snapshot_actuations": self._snapshot_schedule.actuations,
                "checkpoint_actuations": (self._checkpoint_schedule.actuations
                                          if self._checkpoint_schedule else -1),
                "last_check_iteration": self.guards.last_check_iteration}

    def restore_state(self, attrs: dict, arrays: dict) -> None:
        self.t = float(attrs["t"])
        self.iteration = int(attrs["iteration"])
        self.snapshot_count = int(attrs["snapshot_count"])
        self._probe_schedule.actuations = int(attrs["probe_actuations"])
        self._snapshot_schedule.actuations = int(attrs["snapshot_actuations"])
        if self._checkpoint_schedule is not None and int(attrs["checkpoint_actuations"]) >= 0:
            self._checkpoint_schedule.actuations = int(attrs["checkpoint_actuations"])
        self.guards.last_check_iteration = int(attrs["last_check_iteration"])
        for name, lg in self._all_plate_logs():
            lg.restore(arrays[f"{name}_records"])
        self._iters = [int(x) for x in arrays["iterations"]]
        self._dts = [float(x) for x in arrays["dts"]]
        self.guards.removed[:] = arrays["removed"]
        self.guards.frozen_pos = np.asarray(arrays["frozen_pos"]).reshape(-1, 2)

    def _drop_snapshots_after_checkpoint(self):
        # snapshots a killed run wrote after its checkpoint are written again (same names);
        # remove them now so that a resume to an earlier end time leaves none behind
        d = self.run_dir / "snapshots"
        for f in d.glob("particles_*.vtu"):
            try:
                k = int(f.stem.split("_")[-1])
            except ValueError:
                continue
            if k >= self.snapshot_count:
                f.unlink(missing_ok=True)

    def save_checkpoint(self, reason: str = "interval") -> Path:
        path = ckpt.save(self, reason)
        self._last_checkpoint = (self.iteration, self.t, path.name)
        log.info("checkpoint %s at t = %.6g s, step %d (%s)", path.name, self.t, self.iteration,
                 reason)
        self.write_status()
        return path

    def write_status(self, exit_code: int | None = None, message: str = "") -> None:
        """status.json: progress, last checkpoint and guard state (read by `overwash info`)."""
        lc = self._last_checkpoint
        st = {"case": self.case.name, "state": self.state, "t": self.t,
              "end_time": self.case.time.end_time, "steps": self.iteration,
              "exit_code": exit_code, "message": message,
              "last_checkpoint": None if lc is None else {"step": lc[0], "t": lc[1], "file": lc[2]},
              "snapshots": self.snapshot_count, "probe_samples": len(self.probes.time),
              "guards": self.guards.summary(), "overwash_version": __version__}
        atomic_write_text(self.run_dir / "status.json", json.dumps(st, indent=1) + "\n")

    # -- actions ----------------------------------------------------------------------------
    def paddle_x(self, t: float) -> float:
        return self.paddle.face_x(t) if self.paddle is not None else np.nan

    def sample_probes(self):
        active = ~self.guards.removed if self.guards.n_removed else None
        st = self.step.stats
        self.probes.sample(self.t, self.particles, self.paddle_x(self.t), active=active,
                           solve=(st.iterations, st.residual))
        for lg in self.plate_logs:
            lg.sample(self.t, self.particles)

    def write_snapshot(self):
        if self._pvd is None:
            return
        p = self.particles
        name = f"particles_{self.snapshot_count:06d}.vtu"
        hyd = self.case.fluid.density * self.case.fluid.gravity * self.still_level
        removed = np.zeros(p.n, dtype=bool)
        removed[:p.n_fluid] = self.guards.removed
        fields = {"velocity": p.vel, "pressure": p.pressure, "p_over_p_hyd": p.pressure / hyd,
                  "kind": p.kind.astype(np.int32), "free_surface": p.surface.astype(bool),
                  "div_r": p.div_r, "removed": removed}
        group = self.step.plates
        if group is not None:  # the surface bending stress at each plate particle's station
            stress = np.zeros(p.n)
            for plate, m in zip(group.bodies, group.members):
                stress[m] = plate.bending_stress(plate.ref[:, 0])
            fields["bending_stress"] = stress
        write_vtu(self.run_dir / "snapshots" / name, p.pos, fields, time=self.t)
        self._pvd.add(self.t, name)
        self.snapshot_count += 1

    def write_timeseries(self):
        t, eta, pr, px = self.probes.as_arrays()
        its, res = self.probes.solve_arrays()
        c = self.case
        for name, lg in self._all_plate_logs():
            lg.write(self.run_dir / f"{name}.nc", self.run_dir / f"{name}.csv")
        if self.step.plates is not None and any(p.fracture_strength is not None
                                                for p in self.case.geometry.plates):
            self._write_splits()
        write_timeseries(
            self.run_dir / "timeseries.nc", self.run_dir / "timeseries.csv", t,
            {"eta": (eta, "gauge"), "pressure": (pr, "probe"), "paddle_x": px,
             "ppe_iterations": its, "ppe_residual": res},
            station_coords={"gauge_x": (("gauge",), np.asarray(c.output.gauges, float)),
                            "probe_x": (("probe",), self.probes.points[:, 0]),
                            "probe_y": (("probe",), self.probes.points[:, 1])},
            attrs={"eta": {"units": "m", "long_name": "free-surface elevation above still water"},
                   "pressure": {"units": "Pa"}, "paddle_x": {"units": "m"},
                   "ppe_iterations": {"long_name": "pressure-solve iterations of the last step"},
                   "ppe_residual": {"long_name": "relative residual |b - A p| / |b| of the last "
                                                 "step's pressure solve"},
                   "case": c.name, "overwash_version": __version__, "dx": c.resolution.dx,
                   "still_water_level": self.still_level})

    # -- guards -----------------------------------------------------------------------------
    def check(self):
        self.guards.check(self.t, self.iteration)

    # -- signals ----------------------------------------------------------------------------
    def _install_signals(self) -> dict:
        def handler(signum, frame):
            if self._signal is not None and signum == signal.SIGINT:
                raise KeyboardInterrupt  # a second Ctrl-C: stop now, without a checkpoint
            self._signal = signum

        old = {}
        try:
            for s in (signal.SIGINT, signal.SIGTERM):
                old[s] = signal.signal(s, handler)
        except ValueError:  # not the main thread (e.g. a Dask worker): leave signals alone
            pass
        return old

    def _on_signal(self):
        name = signal.Signals(self._signal).name
        self.guards.check(self.t, self.iteration, remove=False)
        self.save_checkpoint(reason=name)
        raise RunStopped(f"{name} received: checkpoint written at t = {self.t:.6g} s, step "
                         f"{self.iteration}; continue with `overwash resume {self.run_dir}`",
                         SIGNAL_EXIT[self._signal])

    # -- loop -------------------------------------------------------------------------------
    def run(self, end_time: float | None = None) -> RunSummary:
        end = self.case.time.end_time if end_time is None else end_time
        ci = self.case.output.check_interval
        if self._probe_schedule.actuations == 0:  # a fresh run: record the initial state
            self.sample_probes()
            self._probe_schedule(self.t)
            self.write_snapshot()
            self._snapshot_schedule(self.t)
            if self._checkpoint_schedule is not None:
                self._checkpoint_schedule(self.t)  # nothing to save at t = 0
        self.state = "running"
        self.write_status()
        wall0 = time.perf_counter()
        steps0 = self.iteration
        progress = _Progress(end, self.particles.n) if self.progress else None
        old_handlers = self._install_signals()
        try:
            while self.t < end - 1e-12:
                if self._signal is not None:
                    self._on_signal()
                dt, limit = self.step.stable_dt()
                self.guards.check_dt(dt, limit, self.t, self.iteration)
                dt_stable = dt
                dt = min(dt, end - self.t)
                try:
                    stats = self.step.advance(self.t, dt, dt_ref=dt_stable)
                except PressureSolveError as exc:
                    self.guards.state = "pressure solve failed"
                    raise RunStopped(f"{exc} at t = {self.t:.6g} s, step {self.iteration}",
                                     EXIT_DIVERGED) from None
                except Exception as exc:  # a bug: stop as a guard does, keeping the output
                    log.exception("unexpected error in the step at t = %.6g s, step %d",
                                  self.t, self.iteration)
                    self.guards.state = "internal error"
                    raise RunStopped(f"internal error in the step at t = {self.t:.6g} s, step "
                                     f"{self.iteration}: {type(exc).__name__}: {exc} (traceback "
                                     f"in {self.run_dir / 'run.log'}; resume from the last "
                                     f"checkpoint)", EXIT_INTERNAL) from exc
                self.t += dt
                self.iteration += 1
                while self.step.plates is not None and len(self._split_rows) < len(self.step.splits):
                    self._pieces_logged(self.step.splits[len(self._split_rows)])
                self._iters.append(stats.iterations)
                self._dts.append(dt)
                self.guards.freeze()
                probe_due = self._probe_schedule(self.t)
                snapshot_due = self._snapshot_schedule(self.t)
                checkpoint_due = (self._checkpoint_schedule is not None
                                  and self._checkpoint_schedule(self.t))
                # the guards also look before anything is written, so that neither a snapshot
                # nor a checkpoint ever holds a state that fails them
                if self.iteration % ci == 0 or snapshot_due or checkpoint_due:
                    self.check()
                if probe_due:
                    self.sample_probes()
                if snapshot_due:
                    self.write_snapshot()
                    self.write_timeseries()
                if checkpoint_due:
                    self.save_checkpoint()
                if progress is not None:
                    progress.update(self.t, self.iteration, dt, stats.iterations)
                if self.iteration % 200 == 0:
                    log.info("t = %.4f s, step %d, dt = %.3e s (%s), PPE iterations %d",
                             self.t, self.iteration, dt, limit, stats.iterations)
            self.check()
            if self._signal is not None:
                self._on_signal()
        except RunStopped as exc:
            log.error("run stopped: %s", exc)
            self.write_timeseries()
            self.state = "interrupted" if exc.exit_code in (EXIT_SIGINT, EXIT_SIGTERM) else "stopped"
            self.write_status(exc.exit_code, str(exc))
            raise
        finally:
            for s, h in old_handlers.items():
                signal.signal(s, h)
            if progress is not None:
                progress.close()
        self.write_timeseries()
        if self._checkpoint_schedule is not None and (
                self._last_checkpoint is None or self._last_checkpoint[0] != self.iteration):
            self.save_checkpoint(reason="end")  # lets `overwash resume --end-time` extend it
        wall = time.perf_counter() - wall0
        steps = self.iteration - steps0
        rate = steps * self.particles.n / wall if wall > 0 else 0.0
        summary = RunSummary(steps, self.t, wall, rate, float(np.mean(self._dts or [0])),
                             float(np.mean(self._iters or [0])), self.run_dir)
        self.state = "finished"
        self.write_status(EXIT_OK)
        log.info("finished: %d steps to t = %.4f s in %.1f s wall, %.3g particle-steps/s, mean dt "
                 "%.3e s, mean PPE iterations %.1f", steps, self.t, wall, rate, summary.mean_dt,
                 summary.mean_iterations)
        return summary


class _Progress:
    """A rich progress bar: simulated time, step, dt, PPE iterations, particle-steps/s, ETA."""

    def __init__(self, end: float, n: int):
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        self.n = n
        self.bar = Progress(TextColumn("t = {task.completed:.3f}/{task.total:.3f} s"), BarColumn(),
                            TextColumn("{task.fields[info]}"), TimeRemainingColumn(),
                            transient=False)
        self.bar.start()
        self.task = self.bar.add_task("run", total=end, info="")
        self.t0 = time.perf_counter()
        self.last = 0

    def update(self, t, step, dt, iters):
        now = time.perf_counter()
        if now - self.last < 0.25:
            return
        self.last = now
        rate = step * self.n / max(now - self.t0, 1e-9)
        self.bar.update(self.task, completed=t,
                        info=f"step {step}  dt {dt:.2e}  PPE it {iters}  {rate:.2e} p-steps/s")

    def close(self):
        self.bar.stop()
