"""Validate the wave basin against piston wave-maker theory (paper Sections 2 and 4.1).

Runs the four wave cases of cases/ (T = 1.2 and 1.5 s at S = 0.1 m and at S = 0.01 m) and
measures, from the gauge records,
  A  = half the mean crest-to-trough height, per gauge, over whole periods in a window that
       starts after the wave front (group velocity) plus a transient and ends before waves
       reflected from the beach toe could return (a conservative bound);
  lambda from the phase lag between gauges (first-harmonic phase against x), and from the
       free surface at t = 3.5 T as the paper did (mean spacing of zero up-crossings).
It prints a table beside linear theory (Eqs. 4-5), the stream-function wavelength for the
measured height (raschii), and the paper's figures, draws the free surface at t = 3.5 T
coloured by u, v and P/P_hyd (Figs. 2-3), and ends with `small_amplitude_max_rel_error=<x>`.

    python validation/waves.py --dx 0.01              # the full check
    python validation/waves.py --dx 0.04 --quick      # a coarse smoke version (CI)
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

CASES = {
    "wave_T1.2": dict(period=1.2, stroke=0.1, paper=(2.35, 0.187)),
    "wave_T1.5": dict(period=1.5, stroke=0.1, paper=(3.38, 0.159)),
    "wave_T1.2_small": dict(period=1.2, stroke=0.01, paper=None),
    "wave_T1.5_small": dict(period=1.5, stroke=0.01, paper=None),
}
DEPTH = 1.0
BEACH_TOE = 5.0
GAUGES = [1.0, 1.5, 2.0, 2.5]  # measuring gauges: clear of the paddle's evanescent modes


def window(period, cg, x_first, x_last, transient_periods, end):
    t0 = x_last / cg + transient_periods * period
    t1 = (2 * BEACH_TOE - x_last) / cg  # earliest return of a reflection to the nearest gauge
    t1 = min(t1, (2 * BEACH_TOE - x_first) / cg, end)
    n = int(np.floor((t1 - t0) / period))
    if n < 1:
        return t0, t0 + period, 1
    return t1 - n * period, t1, n


def run_case(name, spec, dx, out, max_dt, transient, max_end_periods=None):
    from overwash.analysis import crest_to_trough_amplitude, harmonic_fit, wavelength_from_phase, wavelength_from_profile
    from overwash.case import load_case
    from overwash.probes import free_surface_profile
    from overwash.simulation import Simulation
    from overwash.theory import group_velocity

    T = spec["period"]
    cg = group_velocity(T, DEPTH)
    t_end = (2 * BEACH_TOE - GAUGES[0]) / cg + 0.05
    t_end = max(t_end, 3.5 * T + 0.05)
    if max_end_periods is not None:
        t_end = min(t_end, max(max_end_periods, 3.5) * T + 0.05)
    case = load_case(ROOT / "cases" / f"{name}.toml",
                     overrides={"resolution.dx": dx, "time.end_time": t_end, "time.max_dt": max_dt,
                                "output.gauges": GAUGES, "output.snapshot_interval": T / 2})
    sim = Simulation(case, out / name, progress=False)
    wall0 = time.perf_counter()
    sim.run(end_time=3.5 * T)
    xs = np.arange(0.5, 7.5, dx / 2)
    profile = free_surface_profile(sim.particles, xs, case, sim.still_level)
    snap = {k: v.copy() for k, v in sim.particles.arrays().items()}
    snap["n_fluid"] = sim.particles.n_fluid
    snap["t"] = sim.t
    summary = sim.run()
    wall = time.perf_counter() - wall0
    t, eta, _, _ = sim.probes.as_arrays()
    w0, w1, nper = window(T, cg, GAUGES[0], GAUGES[-1], transient, sim.t)
    amps = [crest_to_trough_amplitude(t, eta[:, g], T, w0, w1) for g in range(len(GAUGES))]
    harm = [harmonic_fit(t, eta[:, g], T, w0, w1, trend=True)[0] for g in range(len(GAUGES))]
    lam_phase = wavelength_from_phase(np.asarray(GAUGES), t, eta.T, T, w0, w1)
    # the profile between the paddle's near field and the beach toe
    sel = (xs > 0.5) & (xs < BEACH_TOE)
    lam_profile = wavelength_from_profile(xs[sel], np.nan_to_num(profile[sel]))
    return dict(name=name, period=T, stroke=spec["stroke"], dx=dx, n=sim.particles.n,
                steps=sim.iteration, wall_time=wall, mean_dt=summary.mean_dt,
                mean_iterations=summary.mean_iterations, window=(w0, w1, nper),
                amplitudes=amps, A=float(np.mean(amps)), A_harmonic=float(np.mean(harm)), lam_phase=lam_phase,
                lam_profile=lam_profile), snap, (xs, profile), case


def figure(snap, case, T, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nf = snap["n_fluid"]
    pos, vel, p = snap["pos"][:nf], snap["vel"][:nf], snap["pressure"][:nf]
    m = pos[:, 0] < 8.0
    hyd = case.fluid.density * case.fluid.gravity * DEPTH
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for ax, val, label in zip(axes, (vel[m, 0], vel[m, 1], p[m] / hyd),
                              ("u [m/s]", "v [m/s]", "P / P_hyd")):
        sc = ax.scatter(pos[m, 0], pos[m, 1], c=val, s=0.5, cmap="jet", rasterized=True)
        fig.colorbar(sc, ax=ax, label=label)
        ax.set_aspect("equal")
        ax.set_ylabel("y [m]")
    axes[0].set_title(f"T = {T} s, S = {case.geometry.paddle.stroke} m, dx = {case.resolution.dx} m,"
                      f" t = 3.5 T = {snap['t']:.2f} s")
    axes[-1].set_xlabel("x [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--cases", nargs="*", default=list(CASES))
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation")
    ap.add_argument("--max-dt", type=float, default=5e-3)
    ap.add_argument("--transient-periods", type=float, default=1.5)
    ap.add_argument("--figures", type=Path, default=None, help="also copy figures here")
    ap.add_argument("--max-end-periods", type=float, default=None,
                    help="stop each run after this many periods (>= 3.5; default: until a "
                         "beach reflection could reach the gauges)")
    a = ap.parse_args(argv)
    from overwash.theory import NoSteadyWave, piston_amplitude, stream_function_wavelength, wavelength

    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in a.cases:
        spec = CASES[name]
        res, snap, _, case = run_case(name, spec, a.dx, a.out, a.max_dt, a.transient_periods,
                                      a.max_end_periods)
        T, S = spec["period"], spec["stroke"]
        res["lam_linear"] = wavelength(T, DEPTH)
        res["A_linear"] = piston_amplitude(T, DEPTH, S)
        try:
            res["lam_nonlinear"] = stream_function_wavelength(T, DEPTH, 2 * res["A"])
        except NoSteadyWave:
            res["lam_nonlinear"] = None
        res["paper"] = spec["paper"]
        res["err_lam"] = res["lam_phase"] / res["lam_linear"] - 1
        res["err_A"] = res["A"] / res["A_linear"] - 1
        fig = a.out / f"{name}_t3.5T.png"
        figure(snap, case, T, fig)
        if a.figures:
            a.figures.mkdir(parents=True, exist_ok=True)
            (a.figures / fig.name).write_bytes(fig.read_bytes())
        rows.append(res)
        print(f"# {name}: {res['n']} particles, {res['steps']} steps, {res['wall_time']:.0f} s wall, "
              f"mean dt {res['mean_dt']:.2e} s, mean PPE iterations {res['mean_iterations']:.1f}, "
              f"window [{res['window'][0]:.2f}, {res['window'][1]:.2f}] s ({res['window'][2]} periods), "
              f"A per gauge {', '.join(f'{x:.4f}' for x in res['amplitudes'])} m", flush=True)
        (a.out / f"{name}.json").write_text(json.dumps(res, indent=1, default=float))

    print()
    print(f"dx = {a.dx} m; gauges at x = {GAUGES} m; lambda_phase from the gauges, lambda_3.5T from "
          "the profile at t = 3.5 T")
    hdr = ("case", "lam_phase", "lam_3.5T", "lam_lin", "lam_NL(H)", "lam_paper", "A", "A_1st",
           "A_lin", "A_paper", "err_lam", "err_A")
    print("| " + " | ".join(hdr) + " |")
    print("|" + "---|" * len(hdr))
    for r in rows:
        nl = "breaking" if r["lam_nonlinear"] is None else f"{r['lam_nonlinear']:.3f}"
        pl, pa = (f"{r['paper'][0]:.2f}", f"{r['paper'][1]:.3f}") if r["paper"] else ("-", "-")
        print(f"| {r['name']} | {r['lam_phase']:.3f} | {r['lam_profile']:.3f} | {r['lam_linear']:.3f} | "
              f"{nl} | {pl} | {r['A']:.4f} | {r['A_harmonic']:.4f} | {r['A_linear']:.4f} | {pa} | {100 * r['err_lam']:+.2f} % | "
              f"{100 * r['err_A']:+.2f} % |")
    small = [r for r in rows if r["stroke"] < 0.05]
    if small:
        worst = max(max(abs(r["err_lam"]), abs(r["err_A"])) for r in small)
        print(f"small_amplitude_max_rel_error={worst:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
