"""Breakup: a plate whose surface bending stress exceeds its `fracture_strength` splits there.

The station is put on the boundary between two columns of the plate's particles nearest to
where |sigma| is largest, so that each piece keeps the parent's particles there, already on
the piece's own lattice (the particles of a plate of length l with n columns sit at
(i + 1/2) l/n - l/2). Each piece gets the state of plate_split.split_state:
the mass, linear and angular momentum of its stretch, its chord as pitch and the rest of the
deflection in its own free-free modes, as many as the parent has, less those shorter than
4 dx or 10 thicknesses (piece_modes). With all the parent's modes, the floe case's 5 dx pieces
carried modes down to a wavelength of dx, which their particles cannot resolve, and bending
stresses of 30-60 MPa (the strength was 25 kPa); with the 4 dx limit alone, pieces five
thicknesses long still bent to 0.3-1.3 MPa; with the modes longer than the parent's shortest
alone, a 0.38 m piece of a 1 m plate kept one mode and lost the 2 mm of its share of the
parent's deflection that needed the second. A split
that would leave a piece shorter than the minimum length is not made (the stress of a
free-free plate vanishes at its ends, so this only happens near them).
"""
from __future__ import annotations

import math

import numpy as np

from .plate import PlateBody
from .plate_split import split_state

RESOLVED_WAVELENGTH = 4.0  # the shortest mode wavelength a piece keeps, in dx
THIN_PLATE_WAVELENGTH = 10.0  # and in thicknesses


def settle_time(body: PlateBody) -> float:
    """How long after its split a piece's stress is not tested against the strength: one
    period of its first dry elastic mode. The piece's modal state at the split is a
    least-squares projection of the parent's deflection on modes whose curvature vanishes at
    the new free end, and its curvature overshoots the parent's near that end (a plate split
    at its centre showed each piece, on the next step, more stress than the parent broke at,
    which broke them again at once: docs/numerics.md, "Breakup"); the real crack relaxes that
    stress at the speed of bending waves, i.e. within about that period."""
    if not body.n_modes:
        return 0.0
    k = body.i_pitch + 1
    return 2.0 * math.pi * math.sqrt(body.M[k, k] / body.K[k])


def piece_modes(body: PlateBody, length: float, dx: float) -> int:
    """The parent's number of modes, less those of the piece that its particles do not resolve
    or that are too short for a thin plate: mode n of a free-free piece of length l
    (beta_n l ~ (n + 1/2) pi) has the wavelength 2 l / (n + 1/2), kept down to
    RESOLVED_WAVELENGTH dx and THIN_PLATE_WAVELENGTH thicknesses (Euler-Bernoulli bending
    leaves out shear and rotary inertia, which matter at wavelengths of a few thicknesses)."""
    if not body.n_modes:
        return 0
    shortest = max(RESOLVED_WAVELENGTH * dx, THIN_PLATE_WAVELENGTH * body.thickness)
    n = math.floor(2.0 * length / shortest - 0.5 + 1e-9)
    return max(0, min(body.n_modes, n))


def min_piece_length(spec, dx: float) -> float:
    return spec.min_piece_length if spec.min_piece_length is not None else 5.0 * dx


def split_station(body: PlateBody, s: float, min_length: float) -> float | None:
    """The column boundary nearest to s, or None where a piece would be shorter than min_length."""
    cols = np.unique(np.round(body.ref[:, 0], 12))
    pitch = body.length / len(cols)
    k = round((s + 0.5 * body.length) / pitch)
    s_b = -0.5 * body.length + k * pitch
    half = 0.5 * body.length
    if not (-half + min_length <= s_b <= half - min_length):  # as split_state tests it
        return None
    return s_b


def split_body(case, body: PlateBody, s_b: float, min_length: float):
    """The two PlateBody pieces of `body` split at s_b (a column boundary), with their state,
    and each piece's particles as a mask over the parent's (True: the first piece, s < s_b)."""
    left = body.ref[:, 0] < s_b
    spec = body.spec
    pieces = []
    for mask, (s0, s1) in ((left, (-0.5 * body.length, s_b)), (~left, (s_b, 0.5 * body.length))):
        length = s1 - s0
        modes = piece_modes(body, length, case.resolution.dx)
        pieces.append((mask, s0, s1, length, modes))
    states = [split_state(body, s_b, min_length, n_modes=m)[i] for i, (*_, m) in enumerate(pieces)]
    out = []
    for (mask, s0, s1, length, modes), st in zip(pieces, states):
        piece_spec = spec.model_copy(update={
            "length": length, "x0": float(st.centre[0]), "draft": None, "velocity": (0.0, 0.0),
            "modes": modes})
        ref = body.ref[mask].copy()
        ref[:, 0] -= 0.5 * (s0 + s1)
        piece = PlateBody(case, ref, (float(st.centre[0]), float(st.centre[1])), piece_spec)
        piece.q[:] = 0.0
        piece.qd[:] = 0.0
        if piece.surge:
            piece.qd[piece.i_surge] = st.velocity[0]
        piece.qd[piece.i_heave] = st.velocity[1]
        piece.q[piece.i_pitch] = st.pitch
        piece.qd[piece.i_pitch] = st.pitch_rate
        if piece.n_modes:
            piece.q[piece.i_modes] = st.amplitudes
            piece.qd[piece.i_modes] = st.rates
        out.append((piece, mask))
    return out
