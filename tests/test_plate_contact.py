"""Several plates (bodies/plate_group.py) and their contacts (bodies/plate_contact.py).

References outside the code: the stacked step of uncoupled plates is each plate's own step;
a collision conserves linear and angular momentum (equal, opposite, central impulses); a
head-on elastic collision of equal masses swaps their velocities, a perfectly inelastic one
leaves both at the momentum's velocity (textbook mechanics)."""
import numpy as np
import pytest
import xarray as xr

from overwash.bodies.plate import PlateBody, plate_reference_points
from overwash.bodies.plate_contact import SLOP, PlateContact
from overwash.bodies.plate_group import PlateGroup
from overwash.bodies.plate_split import rigid_momentum
from overwash.case import CaseError, loads_case
from test_plate import TANK

DX = 0.01
ROUND_OFF = 1e-12


def _case(extra_a="", extra_b=""):
    two = TANK.replace("x0 = 1.0\n{plate}", f"x0 = 0.5\n{extra_a}").replace(
        "[geometry.plate]", "[[geometry.plate]]")
    two = two.replace("[solver]", "[[geometry.plate]]\nlength = 0.6\nthickness = 0.02\n"
                      f"density = 800.0\nyoungs_modulus = 25.0e6\nx0 = 1.5\n{extra_b}\n[solver]")
    return loads_case(two.format(end=1.0, time=""))


def _group(case, centres):
    bodies, ranges, start = [], [], 0
    for spec, c in zip(case.geometry.plates, centres):
        ref = plate_reference_points(spec.length, spec.thickness, DX)
        bodies.append(PlateBody(case, ref, c, spec))
        ranges.append((start, start + len(ref)))
        start += len(ref)
    return PlateGroup(bodies, ranges)


def _momentum(group, about=(0.0, 0.0)):
    return sum(rigid_momentum(b.mass, b.inertia, b.centre(), b.centre_velocity(),
                              b.qd[b.i_pitch], np.asarray(about)) for b in group.bodies)


def test_two_plate_case_file_and_its_errors():
    case = _case()
    assert [p.x0 for p in case.geometry.plates] == [0.5, 1.5]
    with pytest.raises(CaseError, match=r"geometry\.plate\[1\]: the plate .* overlaps plate \[0\]"):
        loads_case(TANK.format(end=1.0, plate="", time="").replace("[geometry.plate]", "[[geometry.plate]]")
                   .replace("[solver]", "[[geometry.plate]]\nlength = 0.5\nthickness = 0.02\n"
                            "density = 500.0\nrigid = true\nx0 = 1.6\n[solver]"))
    with pytest.raises(CaseError, match=r"geometry\.plate\[1\]\.density: Input should be greater than 0"):
        loads_case(_case_text(extra_b="density = -1.0"))
    one = loads_case(TANK.format(end=1.0, plate="", time=""))
    assert len(one.geometry.plates) == 1 and one.geometry.plate_label(0) == "geometry.plate"


def _case_text(extra_b):
    text = TANK.replace("x0 = 1.0\n{plate}", "x0 = 0.5").replace("[geometry.plate]", "[[geometry.plate]]")
    return text.replace("[solver]", "[[geometry.plate]]\nlength = 0.6\nthickness = 0.02\n"
                        f"youngs_modulus = 25.0e6\nx0 = 1.5\n{extra_b}\n[solver]").format(end=1.0, time="")


def test_stacked_step_of_uncoupled_plates_is_each_plates_own_step():
    case = _case('surge = "free"', 'surge = "free"')
    group = _group(case, [(0.5, 0.29), (1.5, 0.29)])
    alone = _group(case, [(0.5, 0.29), (1.5, 0.29)]).bodies
    rng = np.random.default_rng(3)
    Ma = [np.diag(rng.uniform(50, 400, b.n_dof)) for b in alone]
    full = np.zeros((group.n_dof, group.n_dof))
    for sl, m in zip(group.slices, Ma):
        full[sl, sl] = m
    group.set_added_mass(full)
    force = rng.normal(0.0, 50.0, group.n_dof)
    guess = rng.normal(0.0, 0.5, group.n_dof)
    for b, m in zip(alone, Ma):
        b.set_added_mass(m)
    for _ in range(3):
        group.advance(force, guess, 2e-3)
        for b, sl in zip(alone, group.slices):
            b.advance(force[sl], guess[sl], 2e-3)
    for b, ref in zip(group.bodies, alone):
        assert np.allclose(b.q, ref.q, rtol=1e-10, atol=1e-15)
        assert np.allclose(b.qd, ref.qd, rtol=1e-10, atol=1e-14)
    phi = group.phi()
    ma, mb = group.members
    assert np.array_equal(phi[ma, group.slices[0]], group.bodies[0].phi())
    assert not phi[ma, group.slices[1]].any() and not phi[mb, group.slices[0]].any()


def _touching(e, pitch=0.0, offset=0.0, apart=0.97):
    """Plate 0 (1 m, 10 kg/m) and plate 1 (0.6 m, 9.6 kg/m) end to end, closing, their end
    particles `apart` dx apart (0.97: within the slop, so that nothing is moved)."""
    case = _case(f'surge = "free"\nrestitution = {e}', f'surge = "free"\nrestitution = {e}')
    # end particles sit dx/2 inside the ends
    group = _group(case, [(0.5, 0.29), (1.0 + 0.3 - (1 - apart) * DX, 0.29 + offset)])
    b0, b1 = group.bodies
    b0.qd[b0.i_surge], b1.qd[b1.i_surge] = 0.3, -0.2
    b0.qd[b0.i_heave] = 0.05
    b0.q[b0.i_pitch] = pitch
    return group, PlateContact(group, np.zeros((0, 2)), DX)


@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_head_on_collision_conserves_momentum_and_follows_restitution(e):
    group, contact = _touching(e)
    b0, b1 = group.bodies
    before = _momentum(group, (1.0, 0.2))
    v_rel = b0.qd[b0.i_surge] - b1.qd[b1.i_surge]
    assert contact.resolve(1e-3) > 0
    after = _momentum(group, (1.0, 0.2))
    assert np.allclose(after, before, rtol=ROUND_OFF, atol=ROUND_OFF * np.abs(before).max())
    v_rel_after = b0.qd[b0.i_surge] - b1.qd[b1.i_surge]
    assert v_rel_after == pytest.approx(-e * v_rel, abs=1e-9)
    # the impulse is horizontal: heave and pitch rates unchanged (the ends are square)
    assert b0.qd[b0.i_heave] == pytest.approx(0.05, abs=1e-12)
    assert abs(b1.qd[b1.i_pitch]) < 1e-9
    # no approach left: a second pass changes nothing
    qd = group.qd.copy()
    contact.resolve(1e-3)
    assert np.allclose(group.qd, qd, rtol=0, atol=1e-12)


def test_off_centre_collision_conserves_angular_momentum():
    group, contact = _touching(0.3, pitch=0.01, offset=0.004)
    b0, b1 = group.bodies
    b0.qd[b0.i_pitch] = 0.4
    for about in [(0.0, 0.0), (1.0, 0.29), (-2.0, 3.0)]:
        g2, c2 = _touching(0.3, pitch=0.01, offset=0.004)
        g2.bodies[0].qd[g2.bodies[0].i_pitch] = 0.4
        before = _momentum(g2, about)
        assert c2.resolve(1e-3) > 0
        after = _momentum(g2, about)
        scale = np.abs(before).max()
        assert np.allclose(after, before, rtol=0, atol=ROUND_OFF * scale), (about, before, after)
    # and the rigid kinetic energy does not grow (e < 1)
    ke = lambda g: sum(0.5 * b.mass * b.centre_velocity() @ b.centre_velocity()
                       + 0.5 * b.inertia * b.qd[b.i_pitch] ** 2 for b in g.bodies)
    g3, c3 = _touching(0.3, pitch=0.01, offset=0.004)
    g3.bodies[0].qd[g3.bodies[0].i_pitch] = 0.4
    k0 = ke(g3)
    c3.resolve(1e-3)
    assert ke(g3) <= k0 * (1 + 1e-12)


@pytest.mark.parametrize("offset", [0.4 * DX, 1.5 * DX])
def test_end_faces_push_along_the_axis_when_the_rows_are_offset(offset):
    """End to end with their particle rows offset in height, the plates meet on their end
    faces: the impulse is along the axis (no heave), whatever the line between the nearest
    particles (up to 24 degrees off the axis at a 0.4 dx offset)."""
    group, contact = _touching(0.0, offset=offset)
    b0, b1 = group.bodies
    b0.qd[b0.i_heave] = 0.0
    before = _momentum(group, (1.0, 0.2))
    assert contact.resolve(1e-3) > 0 and contact.impulses > 0
    assert abs(b0.qd[b0.i_heave]) < 1e-12 and abs(b1.qd[b1.i_heave]) < 1e-12
    after = _momentum(group, (1.0, 0.2))
    assert np.allclose(after, before, rtol=0, atol=ROUND_OFF * np.abs(before).max())


def test_an_overlap_is_projected_apart_keeping_centre_of_mass_and_velocities():
    group, contact = _touching(0.0, apart=0.7)
    mass = np.array([b.mass for b in group.bodies])
    centre = lambda: (mass[:, None] * np.array([b.centre() for b in group.bodies])).sum(0)
    c0 = centre()
    contact.resolve(1e-3)
    qd = group.qd.copy()
    assert contact.projected == pytest.approx((1 - SLOP - 0.7) * DX, rel=1e-9)
    assert np.allclose(centre(), c0, rtol=0, atol=ROUND_OFF)
    x = group.positions()
    a, b = group.members
    r = np.sqrt(((x[a][:, None] - x[b][None]) ** 2).sum(-1)).min()
    assert r == pytest.approx((1 - SLOP) * DX, rel=1e-9)
    contact.resolve(1e-3)  # nothing left to do
    assert np.array_equal(group.qd, qd) and contact.projected == 0.0


def test_a_plate_falling_on_the_floor_stops_there():
    case = loads_case(TANK.format(end=1.0, plate="rigid = true", time=""))
    spec = case.geometry.plates[0]
    ref = plate_reference_points(spec.length, spec.thickness, DX)
    floor = np.column_stack([np.arange(0.0, 2.0, DX) + 0.5 * DX, np.full(200, -0.5 * DX)])
    # the plate's bottom row 0.8 dx above the floor's top row, falling at 0.5 m/s
    body = PlateBody(case, ref, (1.0, -0.5 * DX + 0.8 * DX + 0.5 * DX), spec)
    group = PlateGroup([body], [(0, len(ref))])
    body.qd[body.i_heave] = -0.5
    contact = PlateContact(group, floor, DX)
    y0 = body.q[body.i_heave]
    assert contact.resolve(1e-3) > 0
    # stopped (e = 0), with no velocity to push it out: its position is moved out of the
    # overlap beyond the slop instead, to dx (1 - slop) from the floor
    assert abs(body.qd[body.i_heave]) < 1e-12
    assert abs(body.qd[body.i_pitch]) < 1e-9
    assert body.q[body.i_heave] - y0 == pytest.approx((1 - SLOP - 0.8) * DX, rel=1e-9)
    assert abs(body.q[body.i_pitch]) < 1e-12
    assert contact.projected == pytest.approx((1 - SLOP - 0.8) * DX, rel=1e-9)
    body.q[body.i_heave] += 0.03 * DX  # 0.98 dx apart: within the slop
    body.qd[body.i_heave] = 0.1  # leaving: no impulse
    contact.resolve(1e-3)
    assert body.qd[body.i_heave] == 0.1
    body.qd[body.i_heave] = -0.1  # approaching: stopped, nothing more
    contact.resolve(1e-3)
    assert abs(body.qd[body.i_heave]) < 1e-12


def test_two_floes_collide_in_water_without_passing_through(tmp_path):
    """Two rigid floes (20 and 10 kg/m) in the tank at dx = 2 cm, sent at each other at
    0.2 m/s with e = 0: they meet, do not pass into each other, and move on together; each
    contact step conserves their momentum; each floe has its own log; resumed from the
    checkpoint before the collision, the run ends bit for bit the same."""
    from overwash.simulation import Simulation

    dx = 0.02
    text = TANK.replace("dx = 0.01", f"dx = {dx}").replace("[geometry.plate]", "[[geometry.plate]]")
    text = text.replace("thickness = 0.02\n", "", 1).replace(
        "x0 = 1.0\n{plate}", 'x0 = 0.7\nthickness = 0.04\nrigid = true\nsurge = "free"\n'
        "velocity = [0.2, 0.0]\n")
    text = text.replace("[solver]", "[[geometry.plate]]\nlength = 0.5\nthickness = 0.04\n"
                        'density = 500.0\nrigid = true\nsurge = "free"\nvelocity = [-0.2, 0.0]\n'
                        "x0 = 1.5\n[solver]")
    text = text.replace("probe_interval = 0.01", "probe_interval = 0.01\ncheckpoint_interval = 0.1")
    case = loads_case(text.format(end=0.3, time=""))
    sim = Simulation(case, tmp_path / "run", progress=False)
    contact, group = sim.step.plate_contact, sim.step.plates
    worst = []
    resolve = contact.resolve

    def checked(dt):
        before = _momentum(group, (1.0, 0.3))
        n = resolve(dt)
        after = _momentum(group, (1.0, 0.3))
        if n:
            worst.append(float(np.abs(after - before).max() / np.abs(before).max()))
        return n

    contact.resolve = checked
    sim.run()
    logs = [xr.open_dataset(tmp_path / "run" / f"plate_{i}.nc").load() for i in range(2)]
    assert not (tmp_path / "run" / "plate.nc").exists()
    gap = logs[1].plate_x.values - 0.25 - (logs[0].plate_x.values + 0.5)  # end to end
    assert gap[0] == pytest.approx(2 * dx, rel=1e-9)
    assert gap.min() < 0.05 * dx  # they met
    assert gap.min() > -0.1 * dx  # and did not pass into each other
    assert worst and max(worst) < ROUND_OFF
    u0, u1 = logs[0].plate_u.values[-1], logs[1].plate_u.values[-1]
    assert u0 > 0.02 and abs(u1 - u0) < 0.005  # together, at the momentum's sign

    # resumed from the checkpoint at t = 0.1 s, before they meet
    import shutil

    from overwash.checkpoint import list_checkpoints

    run, again = tmp_path / "run", tmp_path / "again"
    (again / "checkpoints").mkdir(parents=True)
    shutil.copy(run / "case.toml", again / "case.toml")
    first = list_checkpoints(run)[0]
    shutil.copy(first, again / "checkpoints")
    resumed = Simulation.resume(again, progress=False)
    assert 0.05 < resumed.t < 0.15
    resumed.run()
    for name in ("plate_0.csv", "plate_1.csv", "timeseries.csv"):
        assert (run / name).read_bytes() == (again / name).read_bytes(), name


def test_set_reaches_a_plate_of_the_array_by_its_index():
    from overwash.case.loader import parse_overrides

    text = _case_text(extra_b="density = 800.0")
    case = loads_case(text, overrides=parse_overrides(["geometry.plate.1.density=917.0"]))
    assert [p.density for p in case.geometry.plates] == [500.0, 917.0]
    with pytest.raises(CaseError, match="geometry.plate.density: name the table"):
        loads_case(text, overrides=parse_overrides(["geometry.plate.density=917.0"]))
    one = loads_case(TANK.format(end=1.0, plate="", time=""),
                     overrides=parse_overrides(["geometry.plate.density=917.0"]))
    assert one.geometry.plates[0].density == 917.0
