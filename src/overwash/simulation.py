"""The Simulation owns the time loop, the probes, the writers and the guards.

    sim = Simulation(case, run_dir)
    sim.run()

Each pass: choose dt (adaptive limits, or fixed), advance the ISPH step, then let the guards
and every scheduled action (probes, snapshots, time-series flush) look at the new state.
A guard that trips stops the run with a one-line diagnostic and leaves all output written
before it intact.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .bodies.paddle import PaddleMotion
from .case.schema import Case
from .case.toml_out import dumps_toml
from .geometry import build_particles
from .io.atomic import atomic_write_text
from .io.timeseries import write_timeseries
from .io.vtk import PVDSeries, write_vtu
from .isph.ppe import PressureSolveError
from .isph.step import ISPHStep
from .probes import Probes
from .schedules import TimeInterval

log = logging.getLogger("overwash")

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_ESCAPED = 4


class RunStopped(RuntimeError):
    """A guard stopped the run; .exit_code says which."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(message)
        self.exit_code = exit_code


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
                 escape_fraction: float = 0.01):
        self.case = case
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.progress = progress
        self.escape_fraction = escape_fraction
        self.particles = build_particles(case)
        pd = case.geometry.paddle
        self.paddle = PaddleMotion(pd) if pd is not None else None
        self.step = ISPHStep(case, self.particles, self.paddle)
        self.still_level = max(p[1] for r in case.geometry.fluid for p in r.polygon)
        self.probes = Probes(case, self.still_level)
        self.t = 0.0
        self.iteration = 0
        self.snapshot_count = 0
        self._probe_schedule = TimeInterval(case.output.probe_interval)
        self._snapshot_schedule = TimeInterval(case.output.snapshot_interval)
        self._pvd = PVDSeries(self.run_dir / "snapshots", "particles") if case.output.snapshots else None
        xmin, xmax, ymin, ymax = case.domain_bounds()
        margin = 10 * case.h
        self._bounds = (xmin - margin, xmax + margin, ymin - margin, ymax + 2.0)
        self._iters: list[int] = []
        self._dts: list[float] = []
        self._setup_logging()
        atomic_write_text(self.run_dir / "case.toml", dumps_toml(case.model_dump(mode="json")))
        p = self.particles
        log.info("overwash %s: case %s, dx = %g m, h = %g m, %d particles (%d fluid, %d boundary)",
                 __version__, case.name, case.resolution.dx, case.h, p.n, p.n_fluid,
                 p.n - p.n_fluid)

    def _setup_logging(self):
        log.setLevel(logging.INFO)
        for hd in list(log.handlers):
            if getattr(hd, "_overwash_run", False):
                log.removeHandler(hd)
                hd.close()
        fh = logging.FileHandler(self.run_dir / "run.log")
        fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        fh._overwash_run = True
        log.addHandler(fh)

    # -- actions ----------------------------------------------------------------------------
    def paddle_x(self, t: float) -> float:
        return self.paddle.face_x(t) if self.paddle is not None else np.nan

    def sample_probes(self):
        self.probes.sample(self.t, self.particles, self.paddle_x(self.t))

    def write_snapshot(self):
        if self._pvd is None:
            return
        p = self.particles
        name = f"particles_{self.snapshot_count:06d}.vtu"
        hyd = self.case.fluid.density * self.case.fluid.gravity * self.still_level
        write_vtu(self.run_dir / "snapshots" / name, p.pos,
                  {"velocity": p.vel, "pressure": p.pressure, "p_over_p_hyd": p.pressure / hyd,
                   "kind": p.kind.astype(np.int32), "free_surface": p.surface.astype(bool),
                   "div_r": p.div_r}, time=self.t)
        self._pvd.add(self.t, name)
        self.snapshot_count += 1

    def write_timeseries(self):
        t, eta, pr, px = self.probes.as_arrays()
        c = self.case
        write_timeseries(
            self.run_dir / "timeseries.nc", self.run_dir / "timeseries.csv", t,
            {"eta": (eta, "gauge"), "pressure": (pr, "probe"), "paddle_x": px},
            station_coords={"gauge_x": (("gauge",), np.asarray(c.output.gauges, float)),
                            "probe_x": (("probe",), self.probes.points[:, 0]),
                            "probe_y": (("probe",), self.probes.points[:, 1])},
            attrs={"eta": {"units": "m", "long_name": "free-surface elevation above still water"},
                   "pressure": {"units": "Pa"}, "paddle_x": {"units": "m"},
                   "case": c.name, "overwash_version": __version__, "dx": c.resolution.dx,
                   "still_water_level": self.still_level})

    # -- guards -----------------------------------------------------------------------------
    def check(self):
        p = self.particles
        nf = p.n_fluid
        if not (np.isfinite(p.pos[:nf]).all() and np.isfinite(p.vel[:nf]).all()
                and np.isfinite(p.pressure[:nf]).all()):
            bad = np.nonzero(~np.isfinite(p.vel[:nf]).all(axis=1) | ~np.isfinite(p.pressure[:nf]))[0]
            where = p.pos[bad[0]] if len(bad) else p.pos[0]
            raise RunStopped(f"non-finite velocity or pressure at t = {self.t:.6g} s, step "
                             f"{self.iteration}, {len(bad)} particles, first near "
                             f"({where[0]:.3f}, {where[1]:.3f}) m", EXIT_DIVERGED)
        x0, x1, y0, y1 = self._bounds
        out = ((p.pos[:nf, 0] < x0) | (p.pos[:nf, 0] > x1) | (p.pos[:nf, 1] < y0)
               | (p.pos[:nf, 1] > y1))
        n_out = int(out.sum())
        if n_out > self.escape_fraction * nf:
            raise RunStopped(f"{n_out} fluid particles ({100 * n_out / nf:.2f} %) left the domain "
                             f"by t = {self.t:.6g} s, step {self.iteration}", EXIT_ESCAPED)
        self.n_escaped = n_out

    # -- loop -------------------------------------------------------------------------------
    def run(self, end_time: float | None = None) -> RunSummary:
        end = self.case.time.end_time if end_time is None else end_time
        if self.iteration == 0:
            self.sample_probes()
            self._probe_schedule(self.t)
            self.write_snapshot()
            self._snapshot_schedule(self.t)
        wall0 = time.perf_counter()
        steps0 = self.iteration
        progress = _Progress(end, self.particles.n) if self.progress else None
        try:
            while self.t < end - 1e-12:
                dt, limit = self.step.stable_dt()
                dt = min(dt, end - self.t)
                try:
                    stats = self.step.advance(self.t, dt)
                except PressureSolveError as exc:
                    raise RunStopped(f"{exc} at t = {self.t:.6g} s, step {self.iteration}",
                                     EXIT_DIVERGED) from None
                self.t += dt
                self.iteration += 1
                self._iters.append(stats.iterations)
                self._dts.append(dt)
                self.check()
                if self._probe_schedule(self.t):
                    self.sample_probes()
                if self._snapshot_schedule(self.t):
                    self.write_snapshot()
                    self.write_timeseries()
                if progress is not None:
                    progress.update(self.t, self.iteration, dt, stats.iterations)
                if self.iteration % 200 == 0:
                    log.info("t = %.4f s, step %d, dt = %.3e s (%s), PPE iterations %d",
                             self.t, self.iteration, dt, limit, stats.iterations)
        except RunStopped as exc:
            log.error("run stopped: %s", exc)
            self.write_timeseries()
            raise
        finally:
            if progress is not None:
                progress.close()
        self.write_timeseries()
        wall = time.perf_counter() - wall0
        steps = self.iteration - steps0
        rate = steps * self.particles.n / wall if wall > 0 else 0.0
        summary = RunSummary(steps, self.t, wall, rate, float(np.mean(self._dts or [0])),
                             float(np.mean(self._iters or [0])), self.run_dir)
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
