"""Piston paddle motion: the paper's sinusoid, spline-interpolated files, bad files."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from overwash.bodies.paddle import PaddleMotion, read_motion_file
from overwash.case.schema import Paddle

S, T = 0.1, 1.5
W = 2 * math.pi / T


def test_sinusoid_matches_paper_formula():
    m = PaddleMotion(Paddle(x=0.3, top=1.6, stroke=S, period=T))
    for t in np.linspace(0.0, 3 * T, 37):
        assert m.displacement(t) == pytest.approx(S * math.cos(W * t - math.pi), abs=1e-15)
        assert m.velocity(t) == pytest.approx(S * W * math.sin(W * t), abs=1e-14)
        assert m.acceleration(t) == pytest.approx(S * W**2 * math.cos(W * t), abs=1e-13)
        assert m.face_x(t) == pytest.approx(0.3 + S * (1 - math.cos(W * t)), abs=1e-15)
    # Starts at rest at -S, face where the geometry put it, and never moves behind it.
    assert m.displacement(0.0) == pytest.approx(-S)
    assert m.velocity(0.0) == 0.0 and m.face_x(0.0) == 0.3
    assert m.face_range() == pytest.approx((0.3, 0.3 + 2 * S))
    assert m.face_range(T / 4) == pytest.approx((0.3, 0.3 + S))


def test_sinusoid_derivatives_are_consistent():
    m = PaddleMotion(Paddle(top=1.0, stroke=S, period=T))
    h = 1e-6
    for t in [0.1, 0.4, 0.77, 1.3]:
        assert (m.displacement(t + h) - m.displacement(t - h)) / (2 * h) == pytest.approx(m.velocity(t), rel=1e-7)
        assert (m.velocity(t + h) - m.velocity(t - h)) / (2 * h) == pytest.approx(m.acceleration(t), rel=1e-6)


def _write_sampled_sinusoid(path: Path, header: bool, dt: float = 0.01, t_end: float = 3 * T) -> None:
    t = np.arange(0.0, t_end + dt / 2, dt)
    x = S * np.cos(W * t - math.pi)
    lines = (["t,x"] if header else []) + [f"{float(a)!r},{float(b)!r}" for a, b in zip(t, x)]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("header", [True, False])
def test_file_motion_reproduces_sinusoid(tmp_path: Path, header: bool):
    f = tmp_path / "motion.csv"
    _write_sampled_sinusoid(f, header)
    sine = PaddleMotion(Paddle(top=1.6, stroke=S, period=T))
    fm = PaddleMotion(Paddle(top=1.6, motion="file", file=f))
    vmax = S * W
    for t in np.linspace(0.05, 3 * T - 0.05, 301):
        assert abs(fm.velocity(t) - sine.velocity(t)) <= 1e-3 * vmax
        assert abs(fm.displacement(t) - sine.displacement(t)) <= 1e-6 * S
        assert abs(fm.face_x(t) - sine.face_x(t)) <= 1e-6 * S
        assert abs(fm.acceleration(t) - sine.acceleration(t)) <= 1e-2 * vmax * W


def test_file_motion_holds_outside_the_samples(tmp_path: Path):
    f = tmp_path / "m.csv"
    f.write_text("# measured stroke\n0.5, 0.00\n1.0, 0.02\n1.5, 0.05\n2.0, 0.04\n")
    m = PaddleMotion(Paddle(x=1.0, top=1.0, motion="file", file=f))
    # Before the first sample (here t = 0 itself): first value, at rest.
    assert m.displacement(0.0) == 0.0 and m.face_x(0.0) == 1.0
    assert m.velocity(0.2) == 0.0 and m.acceleration(0.2) == 0.0
    # After the last: last value, at rest.
    assert m.displacement(5.0) == 0.04 and m.face_x(5.0) == pytest.approx(1.04)
    assert m.velocity(5.0) == 0.0 and m.acceleration(5.0) == 0.0
    # Through the samples.
    assert m.displacement(1.0) == pytest.approx(0.02)
    lo, hi = m.face_range()
    assert lo <= 1.0 and hi >= 1.05


def test_whitespace_separated_file(tmp_path: Path):
    f = tmp_path / "m.txt"
    f.write_text("t x\n0 0\n1 0.5\n\n2 1.0\n")
    t, x = read_motion_file(f)
    np.testing.assert_array_equal(t, [0, 1, 2])
    np.testing.assert_array_equal(x, [0, 0.5, 1.0])


@pytest.mark.parametrize(
    "text, match",
    [
        (None, "does not exist"),
        ("t,x\n0,0\n", "at least 2 data rows"),
        ("", "at least 2 data rows"),
        ("t,x\n0,0\n0.1,abc\n", "not numeric"),
        ("0,0\nt,x\n0.1,0\n", "not numeric"),
        ("t,x\n0,0\n0.1,nan\n0.2,0\n", "NaN"),
        ("t,x\n0,0\n0.1,inf\n", "infinite"),
        ("t,x\n0,0\n0.2,0\n0.1,0\n", "increase strictly"),
        ("t,x\n0,0\n0,0.1\n", "increase strictly"),
        ("t,x\n0,0,1\n0.1,0,1\n", "expected 2 columns"),
        ("t,x\n0\n0.1\n", "expected 2 columns"),
    ],
)
def test_bad_motion_files(tmp_path: Path, text, match):
    f = tmp_path / "bad.csv"
    if text is not None:
        f.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        read_motion_file(f)
    assert "\n" not in str(info.value)


def test_unreadable_motion_file(tmp_path: Path):
    f = tmp_path / "bin.csv"
    f.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match="cannot be read"):
        read_motion_file(f)
    with pytest.raises(ValueError, match="cannot be read"):
        read_motion_file(tmp_path)  # a directory


COLUMN_L, COLUMN_D, COLUMN_DX = 0.5, 0.2, 0.02


def _piston_column(paddle_keys, solver_keys="", base_dir=None, steps=10):
    """A horizontal column of water (no gravity, a channel closed above and below, free at its
    far end) pushed or pulled by the piston at x = 0, stepped `steps` times at dt = 1 ms with the
    density-invariant source off: in this open column its pull on the particles near the free
    end (short kernel sums inside its div r > 1.9 rows) drove the column 68 % faster than the
    piston, a separate matter. Returns (particles, paddle motion, case, t)."""
    from overwash.case import loads_case
    from overwash.geometry import build_particles
    from overwash.isph.step import ISPHStep
    from overwash.bodies.paddle import PaddleMotion

    L, D = COLUMN_L, COLUMN_D
    case = loads_case(f"""
[fluid]
gravity = 0.0
[resolution]
dx = {COLUMN_DX}
[[geometry.fluid]]
polygon = [[0.0, 0.0], [{L}, 0.0], [{L}, {D}], [0.0, {D}], [0.0, 0.0]]
[[geometry.wall]]
polyline = [[-0.1, 0.0], [{L}, 0.0]]
solid_side = "right"
[[geometry.wall]]
polyline = [[{L}, {D}], [-0.1, {D}]]
solid_side = "right"
[geometry.paddle]
x = 0.0
top = {D}
{paddle_keys}
[solver]
density_relaxation = 0.0
{solver_keys}
[time]
end_time = 0.02
fixed_dt = 1e-3
""", base_dir=base_dir)
    p = build_particles(case)
    paddle = PaddleMotion(case.geometry.paddle)
    step = ISPHStep(case, p, paddle)
    t = 0.0
    for _ in range(steps):
        step.advance(t, 1e-3)
        t += 1e-3
    return p, paddle, case, t


def test_piston_accelerating_a_column_gives_rho_a_l_at_its_face():
    """The paddle-acceleration term of the mirrored wall pressure: a piston starting from rest
    with acceleration a = S w^2 pushes the column as a rigid body; the pressure falls linearly
    from rho a l at the face to 0 at the free end, l the distance from the first particle
    column to the last one (which holds p = 0). Measured: the slope 1.03 rho a, the column 3 %
    ahead of the piston after 10 steps."""
    p, paddle, case, t = _piston_column("stroke = 0.01\nperiod = 1.0")
    dx, D = COLUMN_DX, COLUMN_D
    nf = p.n_fluid
    x, y = p.pos[:nf, 0], p.pos[:nf, 1]
    a = paddle.acceleration(t)
    first = x < x.min() + 0.5 * dx
    last = x.max()
    inner = first & (y > 3 * dx) & (y < D - 3 * dx)  # clear of the channel's corners
    expected = case.fluid.density * a * (last - x[inner])
    assert a > 0.35
    np.testing.assert_allclose(p.pressure[:nf][inner], expected, rtol=0.05)
    # the column moves with the piston
    u = p.vel[:nf, 0][inner]
    np.testing.assert_allclose(u, paddle.velocity(t), rtol=0.05)


def test_piston_pulled_back_leaves_the_column_with_the_pressure_clamped(tmp_path):
    """solver.clamp_negative_pressure: a piston pulled back from the column at a = -0.4 m/s^2
    sucks it along with p = rho a l < 0 at its face; with negative pressures clamped to zero
    the water holds no tension, keeps p >= 0 and stays at rest while the piston leaves it, but
    for the row at the face: the wall's mirrored pressure still carries the piston's
    acceleration (it is not clamped), which pulls that row at about half the piston's."""
    dx, D, a = COLUMN_DX, COLUMN_D, -0.4
    motion = tmp_path / "pull.csv"
    motion.write_text("t,x\n" + "".join(f"{t},{0.5 * a * t * t}\n"
                                        for t in np.linspace(0.0, 0.05, 51)))

    def run(clamp):
        p, _, _, t = _piston_column(f'motion = "file"\nfile = "{motion}"',
                                    f"clamp_negative_pressure = {str(clamp).lower()}",
                                    base_dir=tmp_path)
        nf = p.n_fluid
        x, y = p.pos[:nf, 0], p.pos[:nf, 1]
        inner = (x < x.min() + 0.5 * dx) & (y > 3 * dx) & (y < D - 3 * dx)
        return p.pressure[:nf], p.vel[:nf, 0], inner, x.max() - x[inner], t, x > x.min() + dx

    pr, u, inner, l, t, _ = run(False)
    np.testing.assert_allclose(pr[inner], 1000.0 * a * l, rtol=0.05)  # sucked along
    np.testing.assert_allclose(u[inner], a * t, rtol=0.05)
    pr, u, inner, l, t, behind_face = run(True)
    assert pr.min() >= 0.0
    assert np.abs(u[behind_face]).max() < 0.01 * abs(a * t)  # left behind at rest
    assert np.abs(u[~behind_face]).max() < 0.6 * abs(a * t)


def test_no_channel_between_paddle_and_floor():
    # wall_contact keeps water 0.5 dx from any boundary particle; the gap between the paddle's
    # lowest row and the floor's top row must be narrower than two such distances, or a
    # particle fits through under the paddle (three did in the 5 mm plate run)
    from overwash.case import load_case
    from overwash.geometry import build_particles
    from overwash.particles import PADDLE, WALL

    case = load_case(Path(__file__).resolve().parents[1] / "cases" / "wave_T1.5.toml",
                     overrides={"resolution.dx": 0.02})
    p = build_particles(case)
    dx = case.resolution.dx
    paddle = p.pos[p.kind == PADDLE]
    wall = p.pos[p.kind == WALL]
    under = wall[(wall[:, 0] >= paddle[:, 0].min() - 1e-9) & (wall[:, 0] <= paddle[:, 0].max() + 1e-9)
                 & (wall[:, 1] < case.geometry.paddle.bottom)]
    gap = paddle[:, 1].min() - under[:, 1].max()
    assert paddle[:, 1].min() == pytest.approx(case.geometry.paddle.bottom)
    assert 0.0 < gap < 1.0 * dx  # two contact distances
