"""Step a plate run on from one of its checkpoints with one setting changed, and trace the plate.

A tool for finding out why a plate run misbehaves (docs/numerics.md, "How the stiff plate was
found to need it"): the run is copied, resumed with the change, and every step's plate state
is written to TRACE (time, step, heave, pitch, velocities, accelerations, force, modal
amplitudes, added mass, plate speed, fastest fluid particle); a summary line ends it.

    python validation/plate_trial.py RUN_DIR/checkpoints/checkpoint_000001852.h5 OUT \
        --until 4.2 --interval 10 --unresolved-damping 0.5

The copied run goes to OUT (deleted first); the original run is not touched.
"""
from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from overwash.simulation import Simulation


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--until", type=float, required=True, help="stop at this time [s]")
    ap.add_argument("--interval", type=int, help="added_mass_interval")
    ap.add_argument("--tolerance", type=float, help="added_mass_tolerance")
    ap.add_argument("--unresolved-damping", type=float, help="unresolved_mode_damping")
    ap.add_argument("--damping", type=float, help="the same damping ratio on every elastic mode")
    ap.add_argument("--max-dt", type=float, help="time.max_dt")
    ap.add_argument("--freeze-modes", action="store_true",
                    help="modal masses x 1e8 and amplitudes zeroed: the plate as a rigid body")
    args = ap.parse_args(argv)

    run = args.checkpoint.resolve().parent.parent
    shutil.rmtree(args.out, ignore_errors=True)
    (args.out / "checkpoints").mkdir(parents=True)
    shutil.copy(args.checkpoint, args.out / "checkpoints")
    shutil.copy(run / "case.toml", args.out / "case.toml")
    sim = Simulation.resume(args.out, progress=False)
    step, plates = sim.step, sim.step.plates
    if plates is None:
        print("plate_trial: the run has no plate", file=sys.stderr)
        return 2
    plate = plates.bodies[0]
    spec = plate.spec
    for name, value in (("added_mass_interval", args.interval), ("added_mass_tolerance", args.tolerance),
                        ("unresolved_mode_damping", args.unresolved_damping)):
        if value is not None:
            object.__setattr__(spec, name, value)  # the case models are frozen
    if args.max_dt is not None:
        object.__setattr__(sim.case.time, "max_dt", args.max_dt)
    elastic = range(plate.i_pitch + 1, plate.n_dof)
    if args.damping is not None:
        for k in elastic:
            plate.C[k] = 2.0 * args.damping * math.sqrt(plate.K[k] * plate.M[k, k])
    if args.freeze_modes:
        for k in elastic:
            plate.M[k, k] *= 1e8
            plate.q[k] = plate.qd[k] = plate.qdd[k] = 0.0
    plate._stepper = None  # rebuilt with the changed M, C

    worst = {"heave_acc": 0.0, "pitch_deg": 0.0, "plate_speed": 0.0, "fluid_speed": 0.0, "min_dt": math.inf}
    wall0, steps, nf = time.perf_counter(), 0, sim.particles.n_fluid
    with open(args.out / "trace.txt", "w") as trace:
        while sim.t < args.until:
            dt, limit = step.stable_dt()
            stats = step.advance(sim.t, dt)
            sim.t += dt
            sim.iteration += 1
            steps += 1
            q, qd, qdd, force = plate.q, plate.qd, plate.qdd, plate.last_force
            h, p = plate.i_heave, plate.i_pitch
            fluid_speed = float(np.hypot(*sim.particles.vel[:nf].T).max())
            plate_speed = step._plate_speed()
            worst["heave_acc"] = max(worst["heave_acc"], abs(qdd[h]))
            worst["pitch_deg"] = max(worst["pitch_deg"], abs(math.degrees(q[p])))
            worst["plate_speed"] = max(worst["plate_speed"], plate_speed)
            worst["fluid_speed"] = max(worst["fluid_speed"], fluid_speed)
            worst["min_dt"] = min(worst["min_dt"], dt)
            modes = " ".join(f"{a * 1e3:.3f}" for a in q[plate.i_modes])
            trace.write(f"t={sim.t:.5f} dt={dt:.2e} ({limit}) it={stats.iterations} heave={q[h]:.4f} "
                        f"pitch={math.degrees(q[p]):.2f} qd={qd[h]:.3f},{qd[p]:.3f} qdd={qdd[h]:.1f},{qdd[p]:.1f} "
                        f"Q={force[h]:.0f},{force[p]:.0f} a_mm=[{modes}] "
                        f"Ma={plate.added_mass[h, h]:.0f},{plate.added_mass[p, p]:.1f} "
                        f"refreshes={step.added_mass_updates} plate_speed={plate_speed:.2f} "
                        f"fluid_speed={fluid_speed:.2f}\n")
            trace.flush()
            if dt < 1e-5 or plate_speed > 5.0 or not np.isfinite(q).all():
                print(f"blew up at t = {sim.t:.4f} s")
                break
    print(f"reached t = {sim.t:.4f} s in {steps} steps, {(time.perf_counter() - wall0) / max(steps, 1):.2f} s a step;",
          ", ".join(f"largest {k} {v:.3g}" if k != "min_dt" else f"smallest dt {v:.3g}" for k, v in worst.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
