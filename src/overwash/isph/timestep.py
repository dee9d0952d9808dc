"""Adaptive time step: advective CFL, viscous and body-force limits, capped (Section 4, ERRATA)."""
from __future__ import annotations

import math


def stable_dt(h: float, u_max: float, nu_max: float, g: float, cfl: float, viscous_number: float,
              force_number: float, max_dt: float, wave_limit: float | None = None
              ) -> tuple[float, str]:
    """The smallest of the limits, and which one it was (for the log)."""
    limits = {"max_dt": max_dt}
    if wave_limit is not None:
        limits["gravity_wave"] = wave_limit
    if u_max > 0:
        limits["cfl"] = cfl * h / u_max
    if nu_max > 0:
        limits["viscous"] = viscous_number * h * h / nu_max
    if g > 0:
        limits["force"] = force_number * math.sqrt(h / g)
    name = min(limits, key=limits.get)
    return limits[name], name


# Without the well-balanced pressure solve (solver.well_balanced = false), water at rest with
# nu = 1e-6 was not at rest above dt = 0.13 h / sqrt(g H) and quiet at 0.065; nu = 1e-3 damps
# it (docs/numerics.md, "Well-balanced pressure"). The well-balanced solve needs no such limit.
UNSTABLE_GRAVITY_WAVE_NUMBER = 0.13
SAFE_GRAVITY_WAVE_NUMBER = 0.1
LOW_VISCOSITY = 1e-4  # below this the limit matters


def gravity_wave_limit(h: float, g: float, water_height: float, number: float) -> float:
    """dt <= number * h / sqrt(g H): the long-wave speed sqrt(g H) over a smoothing length."""
    return number * h / math.sqrt(max(g * water_height, 1e-300))
