"""Guards: checks on the state that stop a run before it writes garbage (Oceananigans' NaNChecker).

Each guard that trips raises RunStopped with a one-line diagnostic saying what happened, where
and when, and an exit status:

    3  non-finite values in a field, or a pressure solve that did not converge
    4  more than `output.escape_fraction` of the fluid particles have left the domain
    5  the adaptive time step fell below `time.min_dt`

Particles leaving the domain (beyond the domain's bounding box plus 10 h, or 2 m above it) are
removed from the computation: they are frozen where they left (velocity and pressure zero, so
they set no time step limit and meet no other particle), excluded from the gauges, probes and
these checks, flagged in the snapshots (`removed`) and counted. The arrays keep their size,
which keeps the pressure system's size fixed (see particles.py).
"""
from __future__ import annotations

import logging
import signal

import numpy as np

log = logging.getLogger("overwash")

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_ESCAPED = 4
EXIT_DT_COLLAPSED = 5
EXIT_INTERNAL = 6  # an unexpected error inside a step: a bug, its traceback in run.log
EXIT_SIGINT = 128 + signal.SIGINT  # 130
EXIT_SIGTERM = 128 + signal.SIGTERM  # 143


class RunStopped(RuntimeError):
    """A guard (or a signal) stopped the run; .exit_code says which."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(message)
        self.exit_code = exit_code


class Guards:
    def __init__(self, case, particles):
        self.case = case
        self.p = particles
        nf = particles.n_fluid
        xmin, xmax, ymin, ymax = case.domain_bounds()
        margin = 10 * case.h
        self.bounds = (xmin - margin, xmax + margin, ymin - margin, ymax + 2.0)
        self.escape_fraction = case.output.escape_fraction
        self.removed = np.zeros(nf, dtype=bool)
        self.frozen_pos = np.zeros((0, 2))
        self.last_check_iteration = 0
        self.state = "ok"

    @property
    def n_removed(self) -> int:
        return int(self.removed.sum())

    def freeze(self) -> None:
        """Keep removed particles where they left, at rest (after every step)."""
        if not self.frozen_pos.size:
            return
        idx = np.flatnonzero(self.removed)
        p = self.p
        p.pos[idx] = self.frozen_pos
        p.vel[idx] = 0.0
        p.pressure[idx] = 0.0

    def check_dt(self, dt: float, limit: str, t: float, iteration: int) -> None:
        floor = self.case.time.min_dt
        if self.case.time.fixed_dt is None and floor is not None and dt < floor:
            nf = self.p.n_fluid
            speed = np.sqrt((self.p.vel[:nf] ** 2).sum(axis=1))
            speed[self.removed] = 0.0
            i = int(np.argmax(speed)) if nf else 0
            x, y = self.p.pos[i] if nf else (np.nan, np.nan)
            self.state = "time step collapsed"
            raise RunStopped(f"time step collapsed: dt = {dt:.3e} s ({limit} limit) < min_dt = "
                             f"{floor:g} s at t = {t:.6g} s, step {iteration}; fastest particle "
                             f"{i} ({speed[i] if nf else 0:.3g} m/s) near ({x:.3f}, {y:.3f}) m",
                             EXIT_DT_COLLAPSED)

    def check(self, t: float, iteration: int, remove: bool = True) -> None:
        """Stop on non-finite values; remove particles that left (unless `remove` is False).

        A checkpoint forced by a signal checks with remove=False: removing particles at a step
        where an uninterrupted run would not would make the resumed run differ from it.
        """
        p = self.p
        nf = p.n_fluid
        self.last_check_iteration = iteration
        active = ~self.removed
        fields = {"position": p.pos[:nf], "velocity": p.vel[:nf], "pressure": p.pressure[:nf]}
        for name, arr in fields.items():
            bad_rows = ~np.isfinite(arr).reshape(nf, -1).all(axis=1) & active
            if bad_rows.any():
                bad = np.flatnonzero(bad_rows)
                self.state = f"non-finite {name}"
                raise RunStopped(f"non-finite {name} at t = {t:.6g} s, step {iteration}: "
                                 f"{len(bad)} fluid particles, first {bad[0]} "
                                 f"{_where(p.pos[bad[0]])}", EXIT_DIVERGED)
        if not remove:
            return
        x0, x1, y0, y1 = self.bounds
        pos = p.pos[:nf]
        out = active & ((pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1))
        if out.any():
            new = np.flatnonzero(out)
            self.removed[new] = True
            self.frozen_pos = p.pos[np.flatnonzero(self.removed)].copy()
            log.warning("removed %d fluid particles that left the domain by t = %.6g s, step %d, "
                        "first %s; %d removed in all", len(new), t, iteration,
                        _where(p.pos[new[0]]), self.n_removed)
            self.freeze()
        n_out = self.n_removed
        if n_out > self.escape_fraction * nf:
            self.state = "too many particles left"
            raise RunStopped(f"{n_out} fluid particles ({100 * n_out / nf:.2f} %, more than "
                             f"{100 * self.escape_fraction:g} %) left the domain by t = {t:.6g} s, "
                             f"step {iteration}; the last one {_where(p.pos[np.flatnonzero(self.removed)[-1]])}",
                             EXIT_ESCAPED)

    def summary(self) -> dict:
        return {"state": self.state, "removed_particles": self.n_removed,
                "escape_limit": int(self.escape_fraction * self.p.n_fluid),
                "last_check_step": self.last_check_iteration,
                "check_interval": self.case.output.check_interval,
                "min_dt": self.case.time.min_dt}


def _where(xy) -> str:
    x, y = float(xy[0]), float(xy[1])
    if not (np.isfinite(x) and np.isfinite(y)):
        return "(position not finite)"
    return f"near ({x:.3f}, {y:.3f}) m"
