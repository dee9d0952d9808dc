"""The corrector's wall contact: water stays on the water's side of a fixed wall's surface."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from overwash.case import load_case
from overwash.geometry import build_particles
from overwash.isph.corrector import wall_contact
from overwash.neighbours import CellGrid
from overwash.particles import WALL

CASES = Path(__file__).resolve().parents[1] / "cases"
DX = 0.05


@pytest.fixture(scope="module")
def basin():
    # the paper's wave basin: floor, a 22 degree beach from x = 5 m, an end wall; coarse
    case = load_case(CASES / "wave_T1.2.toml", overrides={"resolution.dx": DX})
    return case, build_particles(case)


def test_wall_normals_and_depths_follow_the_polylines(basin):
    case, p = basin
    w = p.kind == WALL
    pos, nrm, depth = p.pos[w], p.wall_normal[w], p.wall_depth[w]
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-12)
    assert (p.wall_depth[~w] < 0).all()
    # under the flat floor, away from the beach toe: straight up, depth = -y
    floor = (pos[:, 0] > 0.5) & (pos[:, 0] < 4.5)
    np.testing.assert_allclose(nrm[floor], [[0.0, 1.0]] * floor.sum(), atol=1e-12)
    np.testing.assert_allclose(depth[floor], -pos[floor, 1], atol=1e-12)
    # under the beach (from (5, 0) to (9, 1.6)): its upward normal, depth from the line
    slope = np.array([4.0, 1.6]) / np.hypot(4.0, 1.6)
    up = np.array([-slope[1], slope[0]])
    beach = (pos[:, 0] > 5.5) & (pos[:, 0] < 8.5) & (pos[:, 1] > 0.1) & (pos[:, 1] < 1.4)
    assert beach.sum() > 50
    np.testing.assert_allclose(nrm[beach], [up] * beach.sum(), atol=1e-9)
    np.testing.assert_allclose(depth[beach], -(pos[beach] - [5.0, 0.0]) @ up, atol=1e-9)
    # every wall particle lies on the solid side, so the surface is in front of it
    assert (depth >= 0).all() and depth.max() <= 3 * DX + 1e-9


def build_neighbours(pos, radius):
    lo, hi = pos.min(axis=0) - radius, pos.max(axis=0) + radius
    return CellGrid((lo[0], hi[0], lo[1], hi[1]), radius, len(pos)).build(pos, radius)


def _one_particle_in(p, x, v):
    """A single fluid particle at x with velocity v among the basin's wall particles."""
    w = np.flatnonzero(p.kind == WALL)
    pos = np.vstack([x, p.pos[w]])
    vel = np.vstack([v, np.zeros((len(w), 2))])
    normal = np.vstack([[0.0, 0.0], p.wall_normal[w]])
    depth = np.concatenate([[-1.0], p.wall_depth[w]])
    return pos, vel, normal, depth


@pytest.mark.parametrize("depth_in_dx", [0.3, 1.2])
def test_water_behind_a_beach_surface_is_put_back_onto_it(basin, depth_in_dx):
    case, p = basin
    h = case.h
    slope = np.array([4.0, 1.6]) / np.hypot(4.0, 1.6)
    up = np.array([-slope[1], slope[0]])
    # a point on the beach line, then behind it, at the centre of a wall-lattice cell where
    # every wall particle is about 0.7 dx away (the old contact rule let it through)
    on_line = np.array([5.0, 0.0]) + 2.0 * slope
    x = on_line - depth_in_dx * DX * up
    v = np.array([0.3, -1.0])  # running down into the beach
    pos, vel, normal, depth = _one_particle_in(p, x, v)
    nb = build_neighbours(pos, 2.0 * h)
    wall_contact(pos, vel, 1, nb.offsets, nb.indices, DX, normal, depth)
    s = (pos[0] - on_line) @ up
    assert s >= -1e-9 * DX  # on the water's side of (or on) the surface
    assert vel[0] @ up >= -1e-12  # nothing left into the wall
    # only velocity into walls is taken away
    assert np.linalg.norm(vel[0]) <= np.linalg.norm(v) + 1e-12


def test_water_in_front_of_a_wall_is_left_alone(basin):
    case, p = basin
    x = np.array([2.0, 0.5 * DX + 0.7 * DX])  # over the floor, clear of the contact distances
    v = np.array([0.1, -0.2])
    pos, vel, normal, depth = _one_particle_in(p, x, v)
    nb = build_neighbours(pos, 2.0 * case.h)
    wall_contact(pos, vel, 1, nb.offsets, nb.indices, DX, normal, depth)
    np.testing.assert_array_equal(pos[0], x)
    np.testing.assert_array_equal(vel[0], v)


DROP = """
name = "drop"
[fluid]
viscosity = 1.0e-6
[resolution]
dx = 0.02
[[geometry.fluid]]
polygon = [[0.0, 0.0], [0.4, 0.0], [0.4, 0.1], [0.0, 0.1], [0.0, 0.0]]
[[geometry.fluid]]
polygon = [[0.2, 0.6], [{right}, 0.6], [{right}, 0.62], [0.2, 0.62], [0.2, 0.6]]
[[geometry.wall]]
polyline = [[0.0, 1.0], [0.0, 0.0], [0.4, 0.0], [0.4, 1.0]]
solid_side = "right"
[time]
end_time = 1.0
max_dt = 0.002
[output]
snapshots = false
"""


@pytest.mark.parametrize("right", [0.22, 0.26])
def test_a_drop_in_the_air_falls_freely(tmp_path, right):
    """One particle, or a row of three, in the air above a pool: the well-balanced form
    applies the hydrostatic field's gradient where the gradient correction holds; a drop whose
    support is too sparse for it must fall at g (it floated: p - p_h has no gradient there)."""
    from overwash.case import loads_case
    from overwash.simulation import Simulation

    sim = Simulation(loads_case(DROP.format(right=right)), tmp_path / "run", progress=False)
    p = sim.particles
    drop = np.nonzero(p.pos[:p.n_fluid, 1] > 0.5)[0]
    assert len(drop) == (1 if right == 0.22 else 3)
    y0 = p.pos[drop, 1].copy()
    sim.run(end_time=0.2)
    fall = y0 - p.pos[drop, 1]
    g = 9.81
    assert np.allclose(fall, 0.5 * g * 0.2 ** 2, rtol=0.02), fall  # 0.196 m
    assert np.allclose(p.vel[drop, 1], -g * 0.2, rtol=0.02), p.vel[drop]
