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
