"""Prescribed motion of the piston wave maker.

The paper (Tran-Duc et al. 2020) drives the piston with x_mw(t) = S cos(wt - pi), which starts
at rest at -S. The simulation places the paddle face where the geometry says at t = 0 and moves
it by the displacement since then: face_x(t) = x0 + x_mw(t) - x_mw(0). A measured or designed
stroke history can be given instead as a CSV time series, interpolated by a cubic spline so the
paddle velocity and acceleration (needed by the wall boundary condition) are smooth.
"""
from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from ..case.schema import Paddle


def _parse_row(row: list[str]) -> list[float] | None:
    try:
        return [float(c) for c in row]
    except ValueError:
        return None


def read_motion_file(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a paddle motion series.

    Parameters
    ----------
    path : str or os.PathLike
        CSV with two columns, time t [s] and displacement [m], comma- or whitespace-separated,
        with or without one header line. Blank lines and lines starting with '#' are skipped.

    Returns
    -------
    t, x : ndarray
        Strictly increasing times and the displacements at them.

    Raises
    ------
    ValueError
        With a one-line message if the file is missing or unreadable, has fewer than 2 data
        rows, a row that is not two numbers, a NaN or infinite value, or non-increasing times.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"motion file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else type(exc).__name__
        raise ValueError(f"motion file {path} cannot be read: {reason}") from None

    rows: list[list[float]] = []
    first_content = True
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = next(csv.reader([stripped])) if "," in stripped else stripped.split()
        cells = [c.strip() for c in cells]
        values = _parse_row(cells)
        if values is None:
            if first_content:  # a header line such as "t,x"
                first_content = False
                continue
            raise ValueError(f"motion file {path}, line {lineno}: not numeric: {stripped[:60]!r}")
        first_content = False
        if len(values) != 2:
            raise ValueError(f"motion file {path}, line {lineno}: expected 2 columns (t, displacement), "
                             f"got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"motion file {path}, line {lineno}: NaN or infinite value")
        rows.append(values)

    if len(rows) < 2:
        raise ValueError(f"motion file {path}: needs at least 2 data rows, has {len(rows)}")
    data = np.array(rows, dtype=np.float64)
    t, x = data[:, 0], data[:, 1]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"motion file {path}: time must increase strictly, but t = {t[i]} follows "
                         f"t = {t[i - 1]} (data row {i + 1})")
    return t, x


class PaddleMotion:
    """Displacement, velocity and acceleration of the piston paddle.

    Parameters
    ----------
    paddle : overwash.case.schema.Paddle
        The case's paddle. For ``motion = 'file'`` its ``file`` must be a readable path (the
        loader resolves it relative to the case file).

    Notes
    -----
    ``displacement`` is the raw stroke signal (x_mw for 'sinusoidal', the file's second column
    for 'file'); ``face_x`` is the face position, which equals ``paddle.x`` at t = 0.
    For 'file' the signal is a not-a-knot cubic spline through the samples; before the first
    sample it holds the first value and after the last it holds the last value, both at rest
    (zero velocity and acceleration), so a run may be longer than the series.
    """

    def __init__(self, paddle: Paddle) -> None:
        self.paddle = paddle
        self.kind = paddle.motion
        if self.kind == "sinusoidal":
            self.stroke = float(paddle.stroke)
            self.omega = 2.0 * math.pi / float(paddle.period)
        elif self.kind == "file":
            if paddle.file is None:
                raise ValueError("paddle motion 'file' needs a file")
            self.t, self.x = read_motion_file(paddle.file)
            self._spline = CubicSpline(self.t, self.x, bc_type="not-a-knot", extrapolate=False)
            self._dspline = self._spline.derivative(1)
            self._ddspline = self._spline.derivative(2)
        else:  # the schema's Literal makes this unreachable for validated cases
            raise ValueError(f"unknown paddle motion {self.kind!r}")
        self._x0 = self.displacement(0.0)

    def _file_eval(self, spline: CubicSpline | None, t: float) -> float | None:
        # Outside the samples: None tells the caller to hold (position) or report rest (0).
        if t <= self.t[0] or t >= self.t[-1]:
            return None
        return float(spline(t))

    def displacement(self, t: float) -> float:
        """Stroke signal at time ``t`` [m]."""
        if self.kind == "sinusoidal":
            return self.stroke * math.cos(self.omega * t - math.pi)
        if t <= self.t[0]:
            return float(self.x[0])
        if t >= self.t[-1]:
            return float(self.x[-1])
        return float(self._spline(t))

    def velocity(self, t: float) -> float:
        """Paddle velocity at time ``t`` [m/s]."""
        if self.kind == "sinusoidal":
            return self.stroke * self.omega * math.sin(self.omega * t)
        v = self._file_eval(self._dspline, t)
        return 0.0 if v is None else v

    def acceleration(self, t: float) -> float:
        """Paddle acceleration at time ``t`` [m/s^2]."""
        if self.kind == "sinusoidal":
            return self.stroke * self.omega**2 * math.cos(self.omega * t)
        a = self._file_eval(self._ddspline, t)
        return 0.0 if a is None else a

    def face_x(self, t: float) -> float:
        """x of the paddle face at time ``t``; ``paddle.x`` at t = 0 [m]."""
        return float(self.paddle.x) + self.displacement(t) - self._x0

    def face_range(self, t_end: float | None = None) -> tuple[float, float]:
        """(min, max) of the face position over [0, t_end] (all of the motion if None).

        For laying out walls and particles that must stay clear of the moving paddle.
        """
        if self.kind == "sinusoidal":
            x0 = float(self.paddle.x)
            if t_end is None or self.omega * t_end >= math.pi:
                return x0, x0 + 2.0 * self.stroke
            return x0, self.face_x(t_end)
        # After the last sample the face holds still, so [0, min(t_end, t_last)] covers it; the
        # knots plus a dense grid catch the spline's overshoot between samples.
        hi = max(0.0, float(self.t[-1]) if t_end is None else min(t_end, float(self.t[-1])))
        knots = self.t[(self.t > 0) & (self.t < hi)]
        ts = np.unique(np.concatenate([knots, np.linspace(0.0, hi, 2001)]))
        xs = [self.face_x(float(s)) for s in ts]
        return min(xs), max(xs)
