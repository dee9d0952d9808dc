"""The paper's plate cases (Section 4.2) against its reported figures (ERRATA.md).

    python validation/plate.py --dx 0.01
    python validation/plate.py --dx 0.02 --cases plate_T1.5_E25MPa --max-periods 4
    python validation/plate.py --analyse-only --out runs/validation/plate

Runs cases/plate_T{1.2,1.5}_E{25MPa,2.5GPa}.toml (or those given) and measures, over
1 <= t* <= 6 (t* = (t - t0)/T, t0 = T (X0 - L)/lambda, the paper's scaled time): the heave
amplitude (half the mean crest-to-trough range per period), the pitch range, the dominant
elastic mode (largest rms amplitude), the rms of mode 2, and the mean water volume on the plate.
Prints one table beside the paper's figures and draws, per case, heave and pitch, the first four
modal amplitudes and the overwash volume against t* (docs/figures/plate_<case>.png), and the
particles around the plate at t* = 1..6 coloured by speed (docs/figures/plate_<case>_snapshots.png).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PAPER_CASES = ["plate_T1.5_E25MPa", "plate_T1.5_E2.5GPa", "plate_T1.2_E25MPa", "plate_T1.2_E2.5GPa"]
PAPER = {  # ERRATA.md, "Figures the paper reports"
    "1.5": dict(heave=0.12, pitch="-15 .. +16 deg", mode="2"),
    "1.2": dict(heave=0.08, pitch="mostly positive", mode="1 more evident, a2 changes sign"),
}


def run_case(name: str, dx: float, out: Path, max_periods: float | None) -> Path:
    from overwash.case import load_case
    from overwash.guards import RunStopped
    from overwash.simulation import Simulation

    case = load_case(ROOT / "cases" / f"{name}.toml")
    T = case.geometry.paddle.period
    ov = {"resolution.dx": dx}
    if max_periods is not None:
        ov["time.end_time"] = min(case.time.end_time, max_periods * T)
    case = load_case(ROOT / "cases" / f"{name}.toml", overrides=ov)
    sim = Simulation(case, out / name, progress=False)
    try:
        s = sim.run()
        print(f"{name}: {s.steps} steps to t = {s.time:.2f} s in {s.wall_time:.0f} s, mean dt {s.mean_dt:.2e} s, mean PPE iterations {s.mean_iterations:.1f}")
    except RunStopped as exc:
        print(f"{name}: STOPPED: {exc}")
        sim.write_timeseries()
    return out / name


def analyse(run_dir: Path) -> dict:
    import xarray as xr

    with xr.open_dataset(run_dir / "plate.nc") as ds:
        ds = ds.load()
    ts = ds.t_star.values
    w = (ts >= 1.0) & (ts <= 6.0)
    res = dict(name=run_dir.name, t_star_end=float(ts[-1]))
    if w.sum() < 10:
        return res
    heave = ds.heave.values
    per = [heave[(ts >= k) & (ts < k + 1)] for k in range(1, 6) if ((ts >= k) & (ts < k + 1)).sum() > 5]
    res["heave_amp"] = float(np.mean([np.ptp(x) / 2 for x in per]))
    res["heave_range"] = (float(heave[w].min()), float(heave[w].max()))
    res["pitch_range"] = (float(ds.pitch_deg.values[w].min()), float(ds.pitch_deg.values[w].max()))
    modes = [v for v in ds.data_vars if v.startswith("a") and v[1:].isdigit()]
    if modes:
        rms = {m: float(np.sqrt(np.mean(ds[m].values[w] ** 2))) for m in modes}
        res["dominant_mode"] = max(rms, key=rms.get)
        res["a2_rms"] = rms.get("a2", np.nan)
        res["a2_mean"] = float(np.mean(ds["a2"].values[w])) if "a2" in ds else np.nan
    res["overwash_mean"] = float(np.mean(ds.overwash_volume.values[w]))
    res["wet_mean"] = float(np.mean(ds.wet_fraction.values[w]))
    return res


def figures(run_dir: Path, figdir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    from overwash.io.vtk import read_pvd, read_vtu

    with xr.open_dataset(run_dir / "plate.nc") as ds:
        ds = ds.load()
    ts = ds.t_star.values
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(ts, ds.heave.values, label="heave [m]")
    ax0 = ax[0].twinx()
    ax0.plot(ts, ds.pitch_deg.values, color="C1", label="pitch [deg]")
    ax[0].set_ylabel("heave [m]")
    ax0.set_ylabel("pitch [deg]", color="C1")
    for m in ("a1", "a2", "a3", "a4"):
        if m in ds:
            ax[1].plot(ts, ds[m].values, label=m)
    ax[1].set_ylabel("modal amplitude [m]")
    ax[1].legend(ncol=4, fontsize=8)
    ax[2].plot(ts, ds.overwash_volume.values * 1e3)
    ax[2].set_ylabel("water on plate [L/m]")
    ax[2].set_xlabel("t* = (t - t0)/T")
    fig.suptitle(run_dir.name)
    fig.tight_layout()
    fig.savefig(figdir / f"plate_{run_dir.name}.png", dpi=100)
    plt.close(fig)
    series = read_pvd(run_dir / "snapshots" / "particles.pvd")
    if not series:
        return
    times = np.array([t for t, _ in series])
    T, t0 = float(ds.attrs["period"]), float(ds.attrs["t0"])
    x_plate = float(ds.plate_x.values[0])
    fig, axs = plt.subplots(6, 1, figsize=(8, 11))
    for k, a in zip(range(1, 7), axs):
        i = int(np.argmin(abs(times - (t0 + k * T))))
        pos, data = read_vtu(run_dir / "snapshots" / series[i][1])
        near = (abs(pos[:, 0] - x_plate) < 1.5) & (pos[:, 1] > 0.6)
        speed = np.hypot(data["velocity"][near, 0], data["velocity"][near, 1])
        sc = a.scatter(pos[near, 0], pos[near, 1], c=np.where(data["kind"][near] == 3, np.nan, speed),
                       s=1, cmap="viridis", vmin=0, vmax=1.0)
        plate = data["kind"][near] == 3
        a.scatter(pos[near][plate, 0], pos[near][plate, 1], s=1, color="red")
        a.set_aspect("equal")
        a.set_title(f"t* = {(times[i] - t0) / T:.2f}", fontsize=9)
    fig.colorbar(sc, ax=axs, label="|u| [m/s]", shrink=0.5)
    fig.savefig(figdir / f"plate_{run_dir.name}_snapshots.png", dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--cases", nargs="+", default=PAPER_CASES)
    ap.add_argument("--max-periods", type=float, default=None)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation" / "plate")
    ap.add_argument("--analyse-only", action="store_true")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    a = ap.parse_args(argv)
    rows = []
    for name in a.cases:
        run_dir = a.out / name if a.analyse_only else run_case(name, a.dx, a.out, a.max_periods)
        r = analyse(run_dir)
        a.figures.mkdir(parents=True, exist_ok=True)
        figures(run_dir, a.figures)
        rows.append(r)
    print("| case | t* reached | heave amp [m] | paper | pitch range [deg] | paper | dominant mode | paper | "
          "a2 rms [m] | water on plate [L/m] | wet fraction |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        T = "1.5" if "T1.5" in r["name"] else "1.2"
        p = PAPER[T]
        if "heave_amp" not in r:
            print(f"| {r['name']} | {r['t_star_end']:.2f} | (window t* 1-6 not reached) |")
            continue
        print(f"| {r['name']} | {r['t_star_end']:.2f} | {r['heave_amp']:.3f} | {p['heave']} | "
              f"{r['pitch_range'][0]:+.1f} .. {r['pitch_range'][1]:+.1f} | {p['pitch']} | "
              f"{r.get('dominant_mode', '-')} | {p['mode']} | {r.get('a2_rms', np.nan):.4f} | "
              f"{1e3 * r['overwash_mean']:.2f} | {r['wet_mean']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
