"""Schedules: callables on the clock that say when a writer or probe acts.

As in Oceananigans, a TimeInterval keeps a count instead of summing floats: its k-th actuation
is at k * interval, and after a long step it catches up to the latest target. It fires at the
first step at or past each target (the time step is never changed to hit it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class TimeInterval:
    interval: float
    actuations: int = 0

    def __call__(self, t: float) -> bool:
        target = self.actuations * self.interval
        if t + 1e-12 * max(1.0, abs(t)) >= target:
            self.actuations = int(math.floor(t / self.interval + 1e-9)) + 1
            return True
        return False


@dataclass
class IterationInterval:
    every: int
    offset: int = 0

    def __call__(self, iteration: int) -> bool:
        return (iteration - self.offset) % self.every == 0
