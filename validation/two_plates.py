"""Two rigid plates in still water: they float at their Archimedes drafts, and when pushed
together they touch without passing into each other, conserving their momentum.

    python validation/two_plates.py --dx 0.005 --end-time 5

cases/plate_at_rest.toml's 3 m x 0.5 m tank of still water with two rigid plates free to
surge: A (0.8 m x 2 cm, 500 kg/m^3, Archimedes draft 10 mm) at x = 0.9 m moving right at
--speed, and B (0.6 m x 2 cm, 800 kg/m^3, draft 16 mm) 10 cm beyond it moving left at --speed.
Reports each plate's draft over the last third of the run against the water level measured by
the gauges near the walls (target: within 10 % of the thickness); the smallest contact gap at
the end of any step, a particle's disc against the other plate's outline
(bodies/plate_contact.py; target: > -0.1 dx, no interpenetration), and the smallest end-to-end
gap of the two logged rectangles; the largest relative change of the two plates' momentum
(p_x, p_y, L_z) across the impulses of a contact step (target 1 %); and the momentum just
before and after the collision beside its change per sample from the water before it.
Ends with `two_plates_pass=<True|False>`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]

PLATES = """
[[geometry.plate]]
length = 0.8
thickness = 0.02
density = 500.0
rigid = true
surge = "free"
x0 = 0.9
velocity = [{u}, 0.0]

[[geometry.plate]]
length = 0.6
thickness = 0.02
density = 800.0
rigid = true
surge = "free"
x0 = 1.7
velocity = [-{u}, 0.0]
"""


def main(argv=None) -> int:
    from overwash.bodies.plate_split import rigid_momentum
    from overwash.case import loads_case
    from overwash.validate import run_keeping_output
    from overwash.simulation import Simulation

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.005)
    ap.add_argument("--end-time", type=float, default=5.0)
    ap.add_argument("--speed", type=float, default=0.15, help="each plate's initial speed [m/s]")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation" / "two_plates")
    a = ap.parse_args(argv)
    text = (ROOT / "cases" / "plate_at_rest.toml").read_text()
    text = text[:text.index("[geometry.plate]")] + PLATES.format(u=a.speed) + text[text.index("[solver]"):]
    text = text.replace('name = "plate_at_rest"', 'name = "two_plates"')
    case = loads_case(text, overrides={"resolution.dx": a.dx, "time.end_time": a.end_time})
    sim = Simulation(case, a.out, progress=False)
    group, contact = sim.step.plates, sim.step.plate_contact
    jumps, gaps = [], []
    resolve, apply = contact.resolve, contact._apply

    def momentum():
        return sum(rigid_momentum(b.mass, b.inertia, b.centre(), b.centre_velocity(),
                                  b.qd[b.i_pitch], (1.5, 0.5)) for b in group.bodies)

    def checked_apply(which, delta):
        if which != "qd":  # the projection moves the plates and changes no velocity
            return apply(which, delta)
        before = momentum()
        apply(which, delta)
        jumps.append(float(np.abs(momentum() - before).max() / np.abs(before).max()))

    def checked(dt):
        n = resolve(dt)
        if n:
            gap = contact._contacts()[0]
            if len(gap):
                gaps.append(float(gap.min()))
        return n

    contact._apply, contact.resolve = checked_apply, checked
    finished, why = run_keeping_output(sim)
    logs = [xr.open_dataset(a.out / f"plate_{i}.nc").load() for i in range(2)]
    with xr.open_dataset(a.out / "timeseries.nc") as ts:
        level = sim.still_level + np.nanmean(ts.eta.values, axis=1)
    specs = case.geometry.plates
    n = len(level)
    last = slice(2 * n // 3, n)
    print(f"two plates: dx = {a.dx} m, {sim.particles.n} particles, t = {sim.t:.2f} s, "
          f"{sim.iteration} steps, finished = {finished} {why}")
    ok = finished
    for i, (ds, pl) in enumerate(zip(logs, specs)):
        draft = float(np.mean(level[last] - (ds.plate_y.values[last] - 0.5 * pl.thickness)))
        eq = pl.density / case.fluid.density * pl.thickness
        good = abs(draft - eq) <= 0.1 * pl.thickness
        ok &= good
        print(f"  plate {i}: draft (last third) {1000 * draft:.2f} mm, Archimedes {1000 * eq:.2f} mm, "
              f"error {100 * (draft - eq) / pl.thickness:+.1f} % of the thickness")
    gap = (logs[1].plate_x.values - 0.5 * specs[1].length) - (logs[0].plate_x.values + 0.5 * specs[0].length)
    t = logs[0].time.values
    m = [b.mass for b in group.bodies]
    P = m[0] * logs[0].plate_u.values + m[1] * logs[1].plate_u.values
    touch = np.nonzero(gap < 0.05 * a.dx)[0]
    smallest = min(gaps, default=np.inf)
    print(f"  smallest contact gap {smallest / a.dx:+.3f} dx ({len(gaps)} steps in contact); smallest "
          f"end-to-end gap of the logged rectangles {gap.min() / a.dx:+.3f} dx; steps with impulses "
          f"{len(jumps)}, largest momentum change across them {max(jumps, default=0.0):.2e} (relative)")
    ok &= smallest > -0.1 * a.dx and bool(jumps) and max(jumps) < 0.01
    if len(touch) and touch[0] >= 3:
        k = touch[0]
        drag = (P[k - 1] - P[k - 3]) / 2
        print(f"  collision at t = {t[k]:.2f} s: P = {P[k - 1]:+.5f} before, {P[k + 1]:+.5f} "
              f"after (change {P[k + 1] - P[k - 1]:+.5f} over two samples; the water's change "
              f"per sample just before {drag:+.5f}) [kg m/s per m]")
        print(f"  velocities after: {logs[0].plate_u.values[k + 1]:+.4f}, {logs[1].plate_u.values[k + 1]:+.4f} m/s")
    else:
        ok = False
        print("  the plates did not meet")
    print(f"two_plates_pass={ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    sys.exit(main())
