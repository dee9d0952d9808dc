"""Validate the wave basin against piston wave-maker theory (paper Sections 2 and 4.1).

Runs the four wave cases of cases/ (T = 1.2 and 1.5 s at S = 0.1 m in the paper's basin, and at
S = 0.01 m in that basin with its flat part lengthened from 5 m to 8 m) and
measures, from the gauge records,
  A  = half the mean crest-to-trough height, per gauge, over whole periods in a window that
       starts after the wave front (group velocity) plus a transient and ends before waves
       reflected from the beach toe could return (a conservative bound);
  lambda from the phase lag between gauges (first-harmonic phase against x), and from the
       free surface at t = 3.5 T as the paper did (mean spacing of zero up-crossings).
It prints a table beside linear theory (Eqs. 4-5), the stream-function wavelength for the
measured height (raschii), and the paper's figures, draws the free surface at t = 3.5 T
coloured by u, v and P/P_hyd (Figs. 2-3), and ends with `small_amplitude_max_rel_error=<x>`:
the largest relative error in lambda and in the first-harmonic amplitude A_1st of the two
S = 0.01 m cases against linear theory for the case's fluid (the transfer function of Eq. 5
with the laminar viscous decay of the case's nu between paddle and gauges). A_1st is the
amplitude that linear theory predicts; the crest-to-trough A also carries the second
harmonic, which linear theory leaves out (a piston makes a free one besides the bound one,
and they beat along the tank: docs/validation.md). The lines before give the same with A in
place of A_1st, and A against the inviscid transfer function.

    python validation/waves.py --dx 0.01              # the full check (the paper's nu = 1e-3)
    python validation/waves.py --dx 0.01 --viscosity 1e-6 --cases wave_T1.5_small wave_T1.2_small
    overwash validate --quick                         # a coarse smoke version (CI)
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from overwash.validate import (  # noqa: E402 - the shared measurement code
    BEACH_TOE, DEPTH, GAUGES, WAVE_CASES as CASES, analyse_wave, simulate_wave, snapshot_at, window)

__all__ = ["BEACH_TOE", "DEPTH", "GAUGES", "CASES", "snapshot_at", "window", "simulate",
           "analyse", "figure", "main"]


def simulate(name, spec, dx, out, max_dt, max_end_periods=None, viscosity=None, overrides=None):
    """Run one case into out/name (overwash.validate.simulate_wave, on cases/<name>.toml)."""
    return simulate_wave(name, dx, out, max_dt=max_dt, max_end_periods=max_end_periods,
                         case_file=ROOT / "cases" / f"{name}.toml", viscosity=viscosity,
                         overrides=overrides)


def analyse(name, spec, run_dir: Path, transient):
    """Measure A and lambda from a finished run directory (overwash.validate.analyse_wave)."""
    return analyse_wave(name, run_dir, transient)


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
    ap.add_argument("--viscosity", type=float, default=None,
                    help="fluid.viscosity [m^2/s] for the runs (default: the cases' 1e-3, the "
                         "paper's; 1e-6 is real water)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="another case setting for the runs, e.g. solver.shifting=false "
                         "(repeatable)")
    ap.add_argument("--transient-periods", type=float, default=1.5)
    ap.add_argument("--figures", type=Path, default=None, help="also copy figures here")
    ap.add_argument("--analyse-only", action="store_true",
                    help="do not run: measure the run directories already in --out")
    ap.add_argument("--max-end-periods", type=float, default=None,
                    help="stop each run after this many periods (>= 3.5; default: until a "
                         "beach reflection could reach the gauges)")
    a = ap.parse_args(argv)
    from overwash.case.loader import CaseError, parse_overrides
    from overwash.guards import RunStopped
    from overwash.theory import NoSteadyWave, stream_function_wavelength

    try:
        overrides = parse_overrides(a.set)
    except CaseError as exc:
        print(exc, file=sys.stderr)
        return 2

    a.out.mkdir(parents=True, exist_ok=True)
    rows, stopped = [], []
    for name in a.cases:
        spec = CASES[name]
        run = {}
        if not a.analyse_only:
            try:
                run = simulate(name, spec, a.dx, a.out, a.max_dt, a.max_end_periods,
                               a.viscosity, overrides)
            except CaseError as exc:
                print(exc, file=sys.stderr)
                return 2
            except RunStopped as exc:  # a guard stopped the run: say so, measure the others
                print(f"{name}: run stopped: {exc}", file=sys.stderr)
                stopped.append(name)
                continue
        res, snap, case = analyse(name, spec, a.out / name, a.transient_periods)
        res.update(run)
        T = spec["period"]
        try:
            res["lam_nonlinear"] = stream_function_wavelength(T, DEPTH, 2 * res["A"])
        except NoSteadyWave:
            res["lam_nonlinear"] = None
        res["paper"] = spec["paper"]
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
              f"A per gauge {', '.join(f'{x:.4f}' for x in res['amplitudes'])} m, first harmonic "
              f"{', '.join(f'{x:.4f}' for x in res['first_harmonic'])} m, second / first "
              f"{', '.join(f'{x / y:.3f}' for x, y in zip(res['second_harmonic'], res['first_harmonic']))}",
              flush=True)
        (a.out / f"{name}.json").write_text(json.dumps(res, indent=1, default=float))

    print()
    print(f"dx = {rows[0]['dx'] if rows else a.dx} m; lambda_phase from the gauges, lambda_3.5T from "
          "the profile at t = 3.5 T")
    for r in rows:
        print(f"{r['name']}: gauges at x = {r['gauges']} m, beach toe at x = {r['beach_toe']:g} m")
    hdr = ("case", "lam_phase", "lam_3.5T", "lam_lin", "lam_NL(H)", "lam_paper", "A", "A_1st",
           "A_lin", "A_lin+visc", "A_paper", "err_lam", "err_A", "err_A_visc", "err_A_1st",
           "err_A_1st_visc")
    print("| " + " | ".join(hdr) + " |")
    print("|" + "---|" * len(hdr))
    for r in rows:
        nl = "breaking" if r["lam_nonlinear"] is None else f"{r['lam_nonlinear']:.3f}"
        pl, pa = (f"{r['paper'][0]:.2f}", f"{r['paper'][1]:.3f}") if r["paper"] else ("-", "-")
        print(f"| {r['name']} | {r['lam_phase']:.3f} | {r['lam_profile']:.3f} | {r['lam_linear']:.3f} | "
              f"{nl} | {pl} | {r['A']:.4f} | {r['A_harmonic']:.4f} | {r['A_linear']:.4f} | "
              f"{r['A_linear_viscous']:.4f} | {pa} | {100 * r['err_lam']:+.2f} % | "
              f"{100 * r['err_A']:+.2f} % | {100 * r['err_A_viscous']:+.2f} % | "
              f"{100 * r['err_A_1st']:+.2f} % | {100 * r['err_A_1st_viscous']:+.2f} % |")
    print("A_lin+visc: linear theory damped by the case's viscosity between the paddle and each "
          "gauge (theory.progressive_wave_damping), averaged over the gauges")
    small = [r for r in rows if r["stroke"] < 0.05]
    if small:
        # The headline compares with linear theory for the fluid the case specifies: at the
        # paper's nu = 1e-3 m^2/s a linear wave loses 2-3 % of its height between the paddle and
        # the gauges (Lamb's laminar damping), which is physics, not solver error. The
        # comparison with the inviscid transfer function is printed too (docs/validation.md).
        worst_h = max(max(abs(r["err_lam"]), abs(r["err_A_viscous"])) for r in small)
        print(f"small_amplitude_max_rel_error_crest_to_trough={worst_h:.4f}")
        worst_i = max(max(abs(r["err_lam"]), abs(r["err_A"])) for r in small)
        print(f"small_amplitude_max_rel_error_crest_to_trough_inviscid_theory={worst_i:.4f}")
        worst = max(max(abs(r["err_lam"]), abs(r["err_A_1st_viscous"])) for r in small)
        print(f"small_amplitude_max_rel_error={worst:.4f}")
    if stopped:
        print(f"stopped by a guard (not measured): {', '.join(stopped)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
