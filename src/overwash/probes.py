"""Wave gauges and pressure probes.

Wave gauge at x_g: the free surface is the highest y at which the fluid fraction
C(x_g, y) = sum_j V_j W(|(x_g, y) - r_j|) is at least 1/2, found on a vertical scan at dx/4 and
linearly interpolated. This is a kernel average over every particle near the gauge, so it does
not depend on one particle; a lone droplet (V W(0) = 0.49 for sinc5, h = 1.2 dx) never counts,
and C = 1/2 falls half a spacing above the top particle row, where the water's edge is.
Elevation eta = surface y - still-water level (the highest point of the fluid regions).

Pressure probe at x: p(x) = sum_f [p_f + rho g . (x - r_f)] W / sum_f W over fluid neighbours,
the hydrostatic extrapolation of Adami et al. (2012), so a probe on the bottom reads the
pressure at the wall rather than half a spacing above it. NaN where the probe is dry.
"""
from __future__ import annotations

import numpy as np

from .kernels import SINC5_ALPHA_2D, SUPPORT, WENDLAND_C2_ALPHA_2D


def kernel_array(r: np.ndarray, h: float, kernel: str) -> np.ndarray:
    q = np.asarray(r) / h
    inside = q < SUPPORT
    if kernel == "sinc5":
        w = SINC5_ALPHA_2D / h**2 * np.sinc(q / 2.0) ** 5
    else:
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        w = WENDLAND_C2_ALPHA_2D / h**2 * t**4 * (2.0 * q + 1.0)
    return np.where(inside, w, 0.0)


def surface_elevation(pos: np.ndarray, x_gauge: float, dx: float, h: float, kernel: str) -> float:
    """Surface y at x_gauge (NaN where the column is dry); pos holds fluid positions only."""
    near = np.abs(pos[:, 0] - x_gauge) < SUPPORT * h
    col = pos[near]
    if len(col) == 0:
        return np.nan
    vol = dx * dx
    top = col[:, 1].max() + SUPPORT * h
    bottom = col[:, 1].min() - SUPPORT * h
    # scan down from above the highest particle in chunks: the surface is usually within the
    # first chunk, and spray above it (fraction < 1/2) only costs another chunk
    step = 0.25 * dx
    chunk = 48
    prev_y, prev_f = None, None
    y0 = top
    while y0 > bottom:
        ys = y0 - step * np.arange(chunk)
        ys = ys[ys > bottom - step]
        r = np.hypot(x_gauge - col[None, :, 0], ys[:, None] - col[None, :, 1])
        frac = vol * kernel_array(r, h, kernel).sum(axis=1)
        wet = np.nonzero(frac >= 0.5)[0]
        if len(wet):
            k = wet[0]
            if k == 0:
                if prev_y is None:
                    return float(ys[0])
                ya, fa = prev_y, prev_f
            else:
                ya, fa = ys[k - 1], frac[k - 1]
            # interpolate between the dry sample above and the wet one
            return float(ya + (0.5 - fa) / (frac[k] - fa) * (ys[k] - ya))
        prev_y, prev_f = ys[-1], frac[-1]
        y0 = ys[-1] - step
    return np.nan


def probe_pressure(pos, pressure, point, rho0: float, g: float, h: float, kernel: str) -> float:
    d = pos - np.asarray(point)[None, :]
    r = np.hypot(d[:, 0], d[:, 1])
    near = r < SUPPORT * h
    if not np.any(near):
        return np.nan
    w = kernel_array(r[near], h, kernel)
    if w.sum() <= 0:
        return np.nan
    # p_f + rho g . (x - r_f) with g = (0, -g): rho g (y_f - y_x)
    p = pressure[near] + rho0 * g * (pos[near, 1] - point[1])
    return float((p * w).sum() / w.sum())


class Probes:
    """Samples every gauge and pressure probe of a case; keeps the records in memory."""

    def __init__(self, case, still_level: float):
        self.case = case
        self.gauges = np.asarray(case.output.gauges, dtype=float)
        self.points = np.asarray(case.output.pressure_probes, dtype=float).reshape(-1, 2)
        self.still_level = still_level
        self.time: list[float] = []
        self.eta: list[np.ndarray] = []
        self.pressure: list[np.ndarray] = []
        self.paddle_x: list[float] = []
        # the pressure solve of the step that ended at each sample: iterations and the
        # relative residual |b - A p| / |b| it stopped at
        self.ppe_iterations: list[int] = []
        self.ppe_residual: list[float] = []

    def sample(self, t: float, particles, paddle_x: float = np.nan, active=None,
               solve: tuple[int, float] = (0, 0.0)) -> None:
        """Record every gauge and probe; `active` (fluid mask) leaves out removed particles;
        `solve`: (iterations, relative residual) of the last pressure solve."""
        c = self.case
        nf = particles.n_fluid
        pos = particles.pos[:nf]
        fluid_p = particles.pressure[:nf]
        if active is not None:
            pos, fluid_p = pos[active], fluid_p[active]
        d = particles.discretisation
        eta = np.array([surface_elevation(pos, x, d.dx, d.h, d.kernel)
                        for x in self.gauges]) - self.still_level
        pr = np.array([probe_pressure(pos, fluid_p, pt, d.rho0, c.fluid.gravity, d.h, d.kernel)
                       for pt in self.points])
        self.time.append(t)
        self.eta.append(eta)
        self.pressure.append(pr)
        self.paddle_x.append(paddle_x)
        self.ppe_iterations.append(int(solve[0]))
        self.ppe_residual.append(float(solve[1]))

    def truncate(self, t_max: float) -> None:
        """Drop records after t_max (used on resume)."""
        keep = sum(1 for t in self.time if t <= t_max + 1e-12)
        for lst in (self.time, self.eta, self.pressure, self.paddle_x, self.ppe_iterations,
                    self.ppe_residual):
            del lst[keep:]

    def as_arrays(self):
        nt = len(self.time)
        return (np.asarray(self.time), np.asarray(self.eta).reshape(nt, len(self.gauges)),
                np.asarray(self.pressure).reshape(nt, len(self.points)), np.asarray(self.paddle_x))

    def solve_arrays(self):
        """The pressure solve's iterations and residual at each sample time."""
        return (np.asarray(self.ppe_iterations, dtype=np.int64),
                np.asarray(self.ppe_residual, dtype=np.float64))


def free_surface_profile(particles, xs: np.ndarray, case, still_level: float) -> np.ndarray:
    """eta(x) along the tank at one instant (as the paper measured lambda at t = 3.5 T)."""
    pos = particles.pos[: particles.n_fluid]
    d = case.discretisation
    return np.array([surface_elevation(pos, x, d.dx, d.h, d.kernel) for x in xs]) - still_level
