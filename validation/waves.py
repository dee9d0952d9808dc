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


def simulate(name, spec, dx, out, max_dt, max_end_periods=None):
    """Run one case into out/name; snapshots every T/2 (so t = 3.5 T is one of them)."""
    from overwash.case import load_case
    from overwash.simulation import Simulation
    from overwash.theory import group_velocity

    T = spec["period"]
    cg = group_velocity(T, DEPTH)
    t_end = max((2 * BEACH_TOE - GAUGES[0]) / cg + 0.05, 3.5 * T + 0.05)
    if max_end_periods is not None:
        t_end = min(t_end, max(max_end_periods, 3.5) * T + 0.05)
    case = load_case(ROOT / "cases" / f"{name}.toml",
                     overrides={"resolution.dx": dx, "time.end_time": t_end, "time.max_dt": max_dt,
                                "output.gauges": GAUGES, "output.snapshot_interval": T / 2})
    sim = Simulation(case, out / name, progress=False)
    wall0 = time.perf_counter()
    summary = sim.run()
    return dict(n=sim.particles.n, steps=sim.iteration, wall_time=time.perf_counter() - wall0,
                mean_dt=summary.mean_dt, mean_iterations=summary.mean_iterations)


def snapshot_at(run_dir: Path, t_target: float):
    from overwash.io.vtk import read_pvd, read_vtu

    recs = read_pvd(run_dir / "snapshots" / "particles.pvd")
    t, f = min(recs, key=lambda r: abs(r[0] - t_target))
    pos, data = read_vtu(run_dir / "snapshots" / f)
    return t, pos[:, :2], data


def analyse(name, spec, run_dir: Path, transient):
    """Measure A and lambda from a finished run directory (gauges + the t = 3.5 T snapshot)."""
    import xarray as xr

    from overwash.analysis import (crest_to_trough_amplitude, harmonic_fit, wavelength_from_phase,
                                   wavelength_from_profile)
    from overwash.case import load_case
    from overwash.probes import surface_elevation
    from overwash.theory import group_velocity

    T = spec["period"]
    case = load_case(run_dir / "case.toml")
    dx = case.resolution.dx
    with xr.open_dataset(run_dir / "timeseries.nc") as ds:
        t = ds["time"].values
        eta = ds["eta"].values
        xs_g = ds["gauge_x"].values
    cg = group_velocity(T, DEPTH)
    w0, w1, nper = window(T, cg, xs_g[0], xs_g[-1], transient, t[-1])
    amps = [crest_to_trough_amplitude(t, eta[:, g], T, w0, w1) for g in range(len(xs_g))]
    harm = [harmonic_fit(t, eta[:, g], T, w0, w1, trend=True)[0] for g in range(len(xs_g))]
    lam_phase = wavelength_from_phase(xs_g, t, eta.T, T, w0, w1, trend=True)
    ts, pos, data = snapshot_at(run_dir, 3.5 * T)
    fluid = pos[data["kind"] == 0]
    xs = np.arange(0.5, 6.5, dx / 2)
    profile = np.array([surface_elevation(fluid, x, dx, case.h, case.resolution.kernel)
                        for x in xs]) - DEPTH
    lam_profile = wavelength_from_profile(xs, np.nan_to_num(profile), crossings="both")
    return dict(name=name, period=T, stroke=spec["stroke"], dx=dx, window=(w0, w1, nper),
                amplitudes=amps, A=float(np.mean(amps)), A_harmonic=float(np.mean(harm)),
                lam_phase=lam_phase, lam_profile=lam_profile, t_profile=ts), (ts, pos, data), case


def figure(snapshot, case, T, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ts, pos_all, data = snapshot
    fl = data["kind"] == 0
    pos, vel, p = pos_all[fl], data["velocity"][fl], data["pressure"][fl]
    m = pos[:, 0] < 8.0
    hyd = case.fluid.density * case.fluid.gravity * DEPTH
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for ax, val, label in zip(axes, (vel[m, 0], vel[m, 1], p[m] / hyd),
                              ("u [m/s]", "v [m/s]", "P / P_hyd")):
        # colour limits from the 1-99 % range: spray at the shoreline would set them otherwise
        lo, hi = np.percentile(val, [1, 99])
        sc = ax.scatter(pos[m, 0], pos[m, 1], c=val, s=0.5, cmap="jet", vmin=lo, vmax=hi,
                        rasterized=True)
        fig.colorbar(sc, ax=ax, label=label)
        ax.set_aspect("equal")
        ax.set_ylabel("y [m]")
    axes[0].set_title(f"T = {T} s, S = {case.geometry.paddle.stroke} m, dx = {case.resolution.dx} m,"
                      f" t = {ts:.2f} s (3.5 T)")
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
    ap.add_argument("--analyse-only", action="store_true",
                    help="do not run: measure the run directories already in --out")
    ap.add_argument("--max-end-periods", type=float, default=None,
                    help="stop each run after this many periods (>= 3.5; default: until a "
                         "beach reflection could reach the gauges)")
    a = ap.parse_args(argv)
    from overwash.theory import NoSteadyWave, piston_amplitude, stream_function_wavelength, wavelength

    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in a.cases:
        spec = CASES[name]
        run = {}
        if not a.analyse_only:
            run = simulate(name, spec, a.dx, a.out, a.max_dt, a.max_end_periods)
        res, snap, case = analyse(name, spec, a.out / name, a.transient_periods)
        res.update(run)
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
        if run:
            print(f"# {name}: {res['n']} particles, {res['steps']} steps, {res['wall_time']:.0f} s "
                  f"wall, mean dt {res['mean_dt']:.2e} s, mean PPE iterations "
                  f"{res['mean_iterations']:.1f}")
        print(f"# {name}: window [{res['window'][0]:.2f}, {res['window'][1]:.2f}] s ({res['window'][2]} periods), "
              f"A per gauge {', '.join(f'{x:.4f}' for x in res['amplitudes'])} m", flush=True)
        (a.out / f"{name}.json").write_text(json.dumps(res, indent=1, default=float))

    print()
    print(f"dx = {rows[0]['dx'] if rows else a.dx} m; gauges at x = {GAUGES} m; lambda_phase from the gauges, lambda_3.5T from "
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
