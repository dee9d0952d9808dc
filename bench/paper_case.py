"""The paper's T = 1.5 s wave basin at dx = 5 mm through Simulation, and the 7-period estimate.

    python bench/paper_case.py --dx 0.005 --periods 1.0

Runs cases/wave_T1.5.toml at --dx for --periods wave periods (T from the case's paddle) with
overwash.simulation.Simulation, snapshots off, gauges and pressure probes as in the case
(written to --outdir, default a temporary directory that is removed afterwards). Before the
run, a few steps of a tiny basin load the JIT-compiled kernels, so the timed run does not
compile. The wall time is that of Simulation.run() (the time loop with its probes, guards and
time-series output; building the particles and the step object is reported apart). Per-step
dt, PPE iterations and step cost are collected by wrapping the step's advance method.

It then extrapolates the wall time of the paper's whole run, 7 periods (10.5 s simulated),
assuming the wall time per simulated second of the measured stretch, and ends with
`mean_dt=`, `mean_ppe_iterations=`, `wall_s=` and `extrapolated_7_periods_h=`. A benchmark,
not a test.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import WAVE_CASE, header, jit_warmup

FULL_PERIODS = 7  # the paper's run: 7 periods of T = 1.5 s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.005, help="particle spacing [m]")
    ap.add_argument("--periods", type=float, default=1.0, help="simulated wave periods to run")
    ap.add_argument("--case", type=Path, default=WAVE_CASE)
    ap.add_argument("--outdir", type=Path, default=None,
                    help="keep the run directory here (default: a temporary one, removed)")
    a = ap.parse_args(argv)

    from overwash.case import load_case
    from overwash.geometry import still_level
    from overwash.simulation import Simulation
    from overwash.theory import group_velocity

    base = load_case(a.case)
    pd = base.geometry.paddle
    T = pd.period
    end = a.periods * T
    case = load_case(a.case, overrides={"resolution.dx": a.dx, "output.snapshots": False,
                                        "time.end_time": end})
    print(header())
    t_jit = jit_warmup(a.case)
    print(f"# JIT warm-up (a tiny basin, 2 steps, not timed below): {t_jit:.1f} s")

    tmp = None
    outdir = a.outdir
    if outdir is None:
        tmp = tempfile.mkdtemp(prefix="overwash-paper-case-")
        outdir = Path(tmp) / "run"
    try:
        t0 = time.perf_counter()
        sim = Simulation(case, outdir, progress=False)
        t_build = time.perf_counter() - t0
        p = sim.particles
        print(f"# case {case.name}: dx = {case.resolution.dx} m, N = {p.n} ({p.n_fluid} fluid), "
              f"T = {T} s, end time {end:.4g} s ({a.periods:g} periods), snapshots off, "
              f"{len(case.output.gauges)} gauges, {len(case.output.pressure_probes)} probes")
        print(f"# building particles and the step: {t_build:.2f} s (not in wall_s)", flush=True)

        rec = []  # (t_end, dt, PPE iterations, step wall time)
        advance = sim.step.advance

        def recording_advance(t, dt, **kw):
            s = advance(t, dt, **kw)
            rec.append((t + dt, dt, s.iterations, s.timings.get("total", np.nan)))
            return s

        sim.step.advance = recording_advance
        summary = sim.run()
        u_end = float(np.sqrt((p.vel[:p.n_fluid] ** 2).sum(axis=1)).max(initial=0.0))
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)

    r = np.array(rec)
    steps = len(r)
    wall = summary.wall_time
    t_sim = summary.time
    mean_dt = float(r[:, 1].mean())
    mean_it = float(r[:, 2].mean())
    step_cost = float(r[:, 3].mean())
    full = FULL_PERIODS * T
    extrap_s = wall / t_sim * full
    print(f"steps {steps} to t = {t_sim:.4f} s in {wall:.1f} s wall "
          f"({steps * p.n / wall:.3g} particle-steps/s)")
    print(f"dt: mean {mean_dt:.3e} s, min {r[:, 1].min():.3e} s, max {r[:, 1].max():.3e} s")
    print(f"PPE iterations: mean {mean_it:.1f}, max {int(r[:, 2].max())}")
    print(f"time per step: {step_cost:.4f} s in ISPHStep.advance, {wall / steps:.4f} s in the "
          f"loop (probes, guards, output: {wall / steps - step_cost:.4f} s)")
    half = steps // 2
    if half >= 1:
        a1, a2 = r[:half], r[half:]
        print(f"first half of the steps (t <= {a1[-1, 0]:.3f} s): mean dt {a1[:, 1].mean():.3e} s, "
              f"PPE iterations {a1[:, 2].mean():.1f}; second half: mean dt "
              f"{a2[:, 1].mean():.3e} s, PPE iterations {a2[:, 2].mean():.1f}")
    print(f"largest fluid speed at the end: {u_end:.3f} m/s (paddle's largest "
          f"{sim.step._paddle_speed_max:.3f} m/s)")
    print(f"extrapolated to {FULL_PERIODS} periods ({full:g} s simulated) at "
          f"{wall / t_sim:.1f} s wall per simulated second: {extrap_s:.0f} s = "
          f"{extrap_s / 3600:.2f} h")
    depth = still_level(case) - pd.bottom  # still-water depth at the paddle (flat bottom)
    cg = group_velocity(T, depth, case.fluid.gravity)
    t_beach = 5.0 / cg
    if t_sim < t_beach:
        print(f"caveat: the measured stretch ({t_sim / T:.2f} periods) is the quietest part of "
              f"the run. The wave train leaves the paddle at the group speed, {cg:.2f} m/s "
              f"(linear theory, d = {depth:g} m), so it reaches the beach toe (x = 5 m) only at "
              f"t ~ {t_beach:.1f} s ({t_beach / T:.1f} periods); before that there is no "
              f"shoaling, breaking or run-up. Later periods have faster water (a smaller CFL "
              f"step) and, in earlier runs, many more PPE iterations per step "
              f"(docs/performance.md), so the extrapolation is a lower bound.")
    else:
        print(f"caveat: the measured stretch ({t_sim / T:.2f} periods) includes the waves' "
              f"arrival on the beach (t ~ {t_beach:.1f} s at the group speed {cg:.2f} m/s), "
              f"but not all of the later, fuller wave field; the cost per simulated second may "
              f"still grow after it.")
    print(f"mean_dt={mean_dt:.4g}")
    print(f"mean_ppe_iterations={mean_it:.4g}")
    print(f"wall_s={wall:.4g}")
    print(f"extrapolated_7_periods_h={extrap_s / 3600:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
