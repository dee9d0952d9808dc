"""A plate split in two (bodies/plate_split.py): each piece's rigid state carries the mass,
momentum and angular momentum of its stretch of the parent, and its modes the rest of the
deflection. References: the parent's own momentum and energy, summed over its length."""
import numpy as np
import pytest

from overwash.bodies.plate import PlateBody, plate_reference_points
from overwash.bodies.plate_split import rigid_momentum, split_state
from overwash.case import loads_case
from test_plate import TANK

ROUND_OFF = 1e-13  # relative


def _parent(q, qd, modes=6):
    case = loads_case(TANK.format(end=1.0, plate=f'surge = "free"\nmodes = {modes}', time=""))
    pl = PlateBody(case, plate_reference_points(1.0, 0.02, 0.01), (1.0, 0.29))
    pl.q[:len(q)], pl.qd[:len(qd)] = q, qd
    return pl


def _pieces_momentum(pieces, about):
    return sum(rigid_momentum(p.mass, p.inertia, p.centre, p.velocity, p.pitch_rate, about)
               for p in pieces)


def test_split_of_a_rigidly_moving_plate_conserves_mass_momentum_and_energy():
    pl = _parent([0.01, -0.002, 0.03], [0.1, -0.05, 0.2])
    pieces = split_state(pl, 0.13, min_length=0.05)
    assert [p.length for p in pieces] == pytest.approx([0.63, 0.37], rel=1e-15)
    assert sum(p.mass for p in pieces) == pytest.approx(pl.mass, rel=ROUND_OFF)
    about = np.array([0.3, -0.4])
    parent = rigid_momentum(pl.mass, pl.inertia, pl.centre(), pl.centre_velocity(),
                            pl.qd[pl.i_pitch], about)
    assert np.allclose(_pieces_momentum(pieces, about), parent, rtol=ROUND_OFF, atol=0)
    ke = sum(0.5 * p.mass * p.velocity @ p.velocity + 0.5 * p.inertia * p.pitch_rate ** 2
             for p in pieces)
    v = pl.centre_velocity()
    ke_parent = 0.5 * pl.mass * v @ v + 0.5 * pl.inertia * pl.qd[pl.i_pitch] ** 2
    assert ke == pytest.approx(ke_parent, rel=ROUND_OFF)
    # a rigid parent leaves the pieces rigid, on its line and turning with it
    for p in pieces:
        assert np.all(np.abs(p.amplitudes) < 1e-16) and np.all(np.abs(p.rates) < 1e-15)
        assert p.pitch == pytest.approx(0.03, rel=ROUND_OFF)
        assert p.pitch_rate == pytest.approx(0.2, rel=ROUND_OFF)
    # the pieces' centres are the stretches' mass centres: the parent's centre of mass stays
    c = sum(p.mass * p.centre for p in pieces) / pl.mass
    assert np.allclose(c, pl.centre(), rtol=ROUND_OFF, atol=0)


def test_split_of_a_bending_plate_keeps_momentum_and_the_deflection():
    # deflected in modes 1-4 and bending in them, not turning as a whole: then the momenta are
    # exact (with a turning parent they hold to first order in w, as the plate's kinematics)
    a = [0.0, 0.0, 0.02, 2e-3, -1e-3, 5e-4, 3e-4]
    ad = [0.05, 0.02, 0.0, 0.03, 0.01, -0.02, 0.005]
    pl = _parent(a, ad, modes=6)
    pieces = split_state(pl, -0.21, min_length=0.05, n_modes=12)
    about = np.array([1.0, 0.0])
    parent = rigid_momentum(pl.mass, pl.inertia, pl.centre(), pl.centre_velocity(),
                            pl.qd[pl.i_pitch], about)  # the modes carry none
    got = _pieces_momentum(pieces, about)
    assert np.allclose(got, parent, rtol=1e-12, atol=1e-12 * np.abs(parent).max())
    # the pieces' rigid fit plus their own modes give back the parent's deflection
    for p in pieces:
        from overwash.bodies.plate_modes import PlateModes

        s = np.linspace(p.s0, p.s1, 201)
        u = s - 0.5 * (p.s0 + p.s1)
        w = pl.modes.deflection(s, pl.q[pl.i_modes])
        w0 = p.centre - pl.centre()  # along the parent's normal: its mean deflection
        normal = np.array([-np.sin(0.02), np.cos(0.02)])
        rebuilt = (w0 @ normal + np.tan(p.pitch - 0.02) * u
                   + PlateModes(p.length, 12).deflection(u, p.amplitudes))
        assert np.abs(rebuilt - w).max() < 0.02 * np.abs(w).max()


def test_a_piece_shorter_than_the_minimum_is_refused():
    pl = _parent([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="shorter than"):
        split_state(pl, 0.48, min_length=0.05)
