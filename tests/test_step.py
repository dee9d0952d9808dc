"""The ISPH step as a whole (isph/step.py)."""
from pathlib import Path

import numpy as np

from overwash.case import load_case
from overwash.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]


def _dam_break(tmp_path, name):
    case = load_case(ROOT / "cases" / "dam_break.toml",
                     overrides={"resolution.dx": 0.05, "time.end_time": 1.0,
                                "output.snapshots": False})
    sim = Simulation(case, tmp_path / name, progress=False)
    sim.run(end_time=0.2)  # the collapsing column: the particle density is off by tens of %
    return sim


def test_a_step_cut_short_does_not_kick_the_water(tmp_path):
    """The last step before an end time is cut to what is left. The density relaxation's
    source gamma (1 - V sum W) / dt^2 made the velocity change of such a step grow as 1/dt:
    measured at dx = 0.05 m, t = 0.2 s, a step 1000 times shorter than the stable one moved
    the water by 184 m/s. Scaled to the stable step (dt_ref), a short step changes the
    velocities by no more than a normal one does."""
    sim = _dam_break(tmp_path, "a")
    dt, _ = sim.step.stable_dt()
    nf = sim.particles.n_fluid
    u0 = sim.particles.vel[:nf].copy()
    sim.step.advance(sim.t, 1e-3 * dt, dt_ref=dt)
    du_short = np.abs(sim.particles.vel[:nf] - u0).max()
    u1 = sim.particles.vel[:nf].copy()
    sim.step.advance(sim.t + 1e-3 * dt, dt, dt_ref=dt)
    du_normal = np.abs(sim.particles.vel[:nf] - u1).max()
    assert du_short < 2.0 * du_normal < 1.0  # m/s

    # without dt_ref (the step taken as its own reference) the same short step kicks
    sim2 = _dam_break(tmp_path, "b")
    u0 = sim2.particles.vel[:nf].copy()
    sim2.step.advance(sim2.t, 1e-3 * dt)
    assert np.abs(sim2.particles.vel[:nf] - u0).max() > 100.0 * du_short


def _spy_on_list_builds(step):
    """Record the rows and columns of every neighbour list the step builds (and the number of
    pairs that one skin for all would have listed)."""
    captured = {}
    build = step.grid.build

    def spy(pos, *args):
        nl = build(pos, *args)
        d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
        captured["one_skin"] = int((d < args[0]).sum())  # args[0]: 2h + the common skin
        captured["rows"] = np.repeat(np.arange(len(pos)), np.diff(nl.offsets))
        captured["cols"] = nl.indices.copy()
        return nl

    step.grid.build = spy
    return captured


def _assert_list_holds_every_pair(step, captured):
    """Brute force: every fluid pair closer than 2h at r* and at r^{n+1} is in the list in use.
    The shift has moved p.pos after the corrector, at most 0.2 dx (MAX_SHIFT): allowed for."""
    from overwash.kernels import SUPPORT

    p = step.p
    listed = set(zip(captured["rows"].tolist(), captured["cols"].tolist()))
    for pos in (step.pos_star, p.pos):
        d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
        reach = SUPPORT * step.h - (0.2 * p.dx if pos is p.pos else 0.0)
        need = np.argwhere(d[: p.n_fluid] < reach)
        missing = [(i, j) for i, j in need.tolist() if (i, j) not in listed]
        assert not missing, missing[:5]
    return listed


def test_neighbour_list_holds_every_pair_the_step_needs(tmp_path):
    """Each particle's own skin (isph/step.py::particle_skin) replaces one skin sized by the
    fastest particle. The list built at r^n must still hold every pair closer than 2h at r*
    (the pressure solve) and at r^{n+1} (wall contact, shifting): checked against a
    brute-force search over steps of the collapsing dam break, where speeds range from 0 to
    ~2 m/s."""
    sim = _dam_break(tmp_path, "c")
    st, p = sim.step, sim.particles
    captured = _spy_on_list_builds(st)
    for _ in range(5):
        dt, _ = st.stable_dt()
        st.advance(sim.t, dt, dt_ref=dt)
        sim.t += dt
        listed = _assert_list_holds_every_pair(st, captured)
        # not vacuous: the water is moving, and the list is shorter than one skin for all
        assert np.sqrt((p.vel ** 2).sum(axis=1)).max() > 1.0
        assert len(listed) < 0.97 * captured["one_skin"]


def test_a_kept_neighbour_list_still_holds_every_pair(tmp_path):
    """solver.neighbour_list_steps = 4: a list is kept over steps while every particle stays
    inside its skin (isph/step.py::list_holds). Over 12 steps of the collapsing dam break
    (speeds up to ~3.5 m/s; then dt = max_dt = 1 ms, so that the fastest particle moves 0.07h a step
    and lists are kept) the list in use must hold every pair closer than 2h at r* and at
    r^{n+1}, and be kept on some steps and rebuilt on others."""
    case = load_case(ROOT / "cases" / "dam_break.toml",
                     overrides={"resolution.dx": 0.05, "time.end_time": 1.0,
                                "time.max_dt": 0.05, "output.snapshots": False,
                                "solver.neighbour_list_steps": 4})
    sim = Simulation(case, tmp_path / "k4", progress=False)
    st, p = sim.step, sim.particles
    captured = _spy_on_list_builds(st)
    sim.run(end_time=0.15)  # at the CFL-limited step, to the speeds where the check bites
    sim.case.time.max_dt = 0.001
    kept = 0
    for _ in range(12):
        dt, _ = st.stable_dt()
        st.advance(sim.t, dt, dt_ref=dt)
        sim.t += dt
        kept += not st.stats.list_rebuilt
        _assert_list_holds_every_pair(st, captured)
    assert np.sqrt((p.vel ** 2).sum(axis=1)).max() > 1.0
    assert 3 <= kept <= 10, kept


def test_one_step_lists_where_the_cfl_limit_sets_dt(tmp_path):
    """Where the fastest particle moves cfl * h a step, a list could not serve two steps
    within the cell size: with neighbour_list_steps = 4 a new list is then built every step,
    and the run is the same to the bit as with 1."""
    runs = {}
    for k in (1, 4):
        case = load_case(ROOT / "cases" / "dam_break.toml",
                         overrides={"resolution.dx": 0.05, "time.end_time": 1.0,
                                    "time.max_dt": 0.05, "output.snapshots": False})
        sim = Simulation(case, tmp_path / f"k{k}", progress=False)
        sim.run(end_time=0.15)  # the same start for both: the first steps are not CFL-limited
        sim.case.solver.neighbour_list_steps = k
        built, limits = [], []
        for _ in range(6):
            dt, limit = sim.step.stable_dt()
            sim.step.advance(sim.t, dt, dt_ref=dt)
            sim.t += dt
            built.append(sim.step.stats.list_rebuilt)
            limits.append(limit)
        runs[k] = (sim.particles.pos.copy(), sim.particles.vel.copy(), built, limits)
    assert all(lim == "cfl" for lim in runs[4][3]), runs[4][3]
    assert all(runs[4][2])
    assert runs[1][0].tobytes() == runs[4][0].tobytes()
    assert runs[1][1].tobytes() == runs[4][1].tobytes()
