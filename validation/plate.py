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
Then one line per statement of the paper (ERRATA.md: amplitudes, heave period, pitch lagging heave,
mode 2 dominant and mostly negative, its fall with stiffness, more water on the stiffer plate and
on the front half, pitch mostly positive and a2 changing sign at T = 1.2 s, ...) with what the runs
show, ending with `plate_amplitudes_within_20pct=` and `plate_findings_same=<n>/<judged>`.
A run that stopped early is analysed over the part of the window it reached (column "t* reached");
`--t-star-max` shortens the window, to compare runs over a common one. `--compare-out` analyses
the same cases in a second run folder (another dx) and prints both side by side, a table per
period of t* (heave mean and half-range, pitch extremes, a2 rms, water on the plate) and
draws both runs overlaid (plate_<case>_resolution.png in --figures).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PAPER_CASES = ["plate_T1.5_E25MPa", "plate_T1.5_E2.5GPa", "plate_T1.2_E25MPa", "plate_T1.2_E2.5GPa"]
PAPER = {  # ERRATA.md, "Figures the paper reports"
    "1.5": dict(heave=0.12, pitch="-15 .. +16 deg", pitch_range=(-15.0, 16.0), mode="2"),
    "1.2": dict(heave=0.08, pitch="mostly positive", mode="1 more evident, a2 changes sign"),
}


def run_case(name: str, dx: float, out: Path, max_periods: float | None,
             overrides: dict | None = None) -> Path:
    from overwash.case import load_case
    from overwash.guards import RunStopped
    from overwash.simulation import Simulation

    case = load_case(ROOT / "cases" / f"{name}.toml")
    T = case.geometry.paddle.period
    ov = {"resolution.dx": dx, **(overrides or {})}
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


def _series(run_dir: Path):
    """The run's plate time series (plate.nc), loaded and closed."""
    import xarray as xr

    with xr.open_dataset(run_dir / "plate.nc") as ds:
        return ds.load()


def analyse(run_dir: Path, t_star_max: float = 6.0) -> dict:
    ds = _series(run_dir)
    ts = ds.t_star.values
    w = (ts >= 1.0) & (ts <= t_star_max)
    res = dict(name=run_dir.name, t_star_end=float(ts[-1]), dx=float(ds.attrs["dx"]),
               period=float(ds.attrs["period"]))
    if w.sum() < 10:
        return res
    heave, pitch = ds.heave.values, ds.pitch_deg.values
    T, dt = float(ds.attrs["period"]), float(np.diff(ds.time.values).mean())
    # whole periods only: a period cut short by the end of the run would read too small
    periods = [(ts >= k) & (ts < k + 1) for k in range(1, int(np.floor(t_star_max + 1e-9)))]
    per = [heave[m] for m in periods if m.sum() >= 0.9 * T / dt]
    if not per:
        return res
    res["heave_amp"] = float(np.mean([np.ptp(x) / 2 for x in per]))
    res["heave_range"] = (float(heave[w].min()), float(heave[w].max()))
    res["pitch_range"] = (float(pitch[w].min()), float(pitch[w].max()))
    modes = [v for v in ds.data_vars if v.startswith("a") and v[1:].isdigit()]
    if modes:
        rms = {m: float(np.sqrt(np.mean(ds[m].values[w] ** 2))) for m in modes}
        res["dominant_mode"] = max(rms, key=rms.get)
        res["a2_rms"] = rms.get("a2", np.nan)
        if "a1" in rms:
            res["a1_rms"] = rms["a1"]
    if "a2" in ds:
        a2 = ds.a2.values[w]
        res["a2_mean"] = float(np.mean(a2))
        res["a2_negative_fraction"] = float(np.mean(a2 < 0))
        res["a2_extremes"] = (float(a2.min()), float(a2.max()))
    res["overwash_mean"] = float(np.mean(ds.overwash_volume.values[w]))
    res["wet_mean"] = float(np.mean(ds.wet_fraction.values[w]))
    res["pitch_positive_fraction"] = float(np.mean(pitch[w] > 0))
    res["pitch_lag_periods"] = _lag(heave[w], pitch[w], dt, T)
    res["heave_period"] = _dominant_period(heave[w], dt)
    submerged = np.nonzero(w & (ds.wet_fraction.values >= 1.0))[0]
    res["first_submerged_t_star"] = float(ts[submerged[0]]) if len(submerged) else np.nan
    res.update(_front_back(run_dir, float(ds.attrs["t0"]), T, float(ds.attrs["dx"]), t_star_max))
    return res


def _dominant_period(x: np.ndarray, dt: float) -> float:
    """Period of the largest peak of the detrended signal's spectrum."""
    x = x - x.mean()
    n = 16 * len(x)  # zero-padded, so the peak is not rounded to a 1/(window) frequency bin
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x)), n))
    f = np.fft.rfftfreq(n, dt)
    return float(1.0 / f[1 + np.argmax(spec[1:])])


def _lag(a: np.ndarray, b: np.ndarray, dt: float, period: float) -> float:
    """How far b lags a, in wave periods (in [-0.5, 0.5)), from their cross-correlation."""
    a = a - a.mean()
    b = b - b.mean()
    n = int(round(period / dt))
    lags = np.arange(-n // 2, n // 2 + 1)
    cc = [np.mean(a[max(0, -k): len(a) - max(0, k)] * b[max(0, k): len(b) - max(0, -k)]) for k in lags]
    return float(lags[int(np.argmax(cc))] * dt / period)


def _front_back(run_dir: Path, t0: float, T: float, dx: float, t_star_max: float) -> dict:
    """Water above the plate's front (wave-side) and back halves, from the particle snapshots.

    Per snapshot with 1 <= t* <= t_star_max: the plate's top in columns dx wide is its highest plate
    particle; fluid particles in a column above that top are water on the plate (area dx^2 each).
    Snapshots are a quarter period apart, so these are means over about 20 samples.
    """
    from overwash.io.vtk import read_pvd, read_vtu
    from overwash.particles import FLUID, PLATE

    try:
        series = read_pvd(run_dir / "snapshots" / "particles.pvd")
    except (OSError, ValueError):
        return {}
    front, back = [], []
    for t, name in series:
        if not 1.0 <= (t - t0) / T <= t_star_max:
            continue
        pos, data = read_vtu(run_dir / "snapshots" / name)
        kind = data["kind"]
        plate = pos[kind == PLATE]
        fluid = pos[kind == FLUID]
        x0, x1, xc = plate[:, 0].min(), plate[:, 0].max(), plate[:, 0].mean()
        nb = max(1, int(round((x1 - x0) / dx)))
        col = lambda x: np.clip(((x - x0) / (x1 - x0) * nb).astype(int), 0, nb - 1)
        top = np.full(nb, -np.inf)
        np.maximum.at(top, col(plate[:, 0]), plate[:, 1])
        on = (fluid[:, 0] >= x0) & (fluid[:, 0] <= x1)
        f = fluid[on]
        above = f[:, 1] > top[col(f[:, 0])]
        front.append(np.sum(above & (f[:, 0] < xc)) * dx * dx)
        back.append(np.sum(above & (f[:, 0] >= xc)) * dx * dx)
    if not front:
        return {}
    return {"overwash_front": float(np.mean(front)), "overwash_back": float(np.mean(back))}


def figures(run_dir: Path, figdir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from overwash.io.vtk import read_pvd, read_vtu
    from overwash.particles import PLATE

    ds = _series(run_dir)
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
        sc = a.scatter(pos[near, 0], pos[near, 1], c=np.where(data["kind"][near] == PLATE, np.nan, speed),
                       s=1, cmap="viridis", vmin=0, vmax=1.0)
        plate = data["kind"][near] == PLATE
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
    ap.add_argument("--max-periods", type=float, default=None,
                    help="end each run after this many wave periods from t = 0 (not from the "
                    "plate's t0: t* = max_periods - t0/T at the end)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "validation" / "plate")
    ap.add_argument("--analyse-only", action="store_true")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="another case setting for the runs, e.g. solver.well_balanced=false "
                    "(repeatable)")
    ap.add_argument("--t-star-max", type=float, default=6.0,
                    help="end of the analysis window 1 <= t* <= T* (default 6; shorter, to compare "
                    "runs that stopped early over a common window)")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    ap.add_argument("--compare-out", type=Path, default=None,
                    help="also analyse the same cases in this run folder (e.g. another dx) and print "
                    "the two side by side (the resolution study)")
    a = ap.parse_args(argv)
    from overwash.case.loader import CaseError, parse_overrides

    try:
        overrides = parse_overrides(a.set)
        if not a.analyse_only:  # a bad setting: one line and exit 2 before any run starts
            from overwash.case import load_case
            for name in a.cases:
                load_case(ROOT / "cases" / f"{name}.toml", overrides=overrides)
    except CaseError as exc:
        print(exc, file=sys.stderr)
        return 2
    rows = []
    for name in a.cases:
        run_dir = (a.out / name if a.analyse_only
                   else run_case(name, a.dx, a.out, a.max_periods, overrides))
        r = analyse(run_dir, a.t_star_max)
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
            print(f"| {r['name']} | {r['t_star_end']:.2f} | (no whole period from t* = 1) |")
            continue
        print(f"| {r['name']} | {r['t_star_end']:.2f} | {r['heave_amp']:.3f} | {p['heave']} | "
              f"{r['pitch_range'][0]:+.1f} .. {r['pitch_range'][1]:+.1f} | {p['pitch']} | "
              f"{r.get('dominant_mode', '-')} | {p['mode']} | {r.get('a2_rms', np.nan):.4f} | "
              f"{1e3 * r['overwash_mean']:.2f} | {r['wet_mean']:.2f} |")
    findings(rows)
    if a.compare_out is not None:
        compare(rows, [analyse(a.compare_out / name, a.t_star_max) for name in a.cases])
        for name in a.cases:
            pair = (a.out / name, a.compare_out / name)
            per_period(pair, a.t_star_max)
            resolution_figure(pair, a.figures, a.t_star_max)
    return 0


def per_period(runs: tuple[Path, Path], t_star_max: float) -> None:
    """Heave mean and half-range, pitch extremes, a2 rms and water on the plate per period of
    t* from t* = 1, for the two runs of a comparison: where the two part ways, and when."""
    series = [_series(r) for r in runs]
    end = min(t_star_max, *(float(ds.t_star.values[-1]) for ds in series))
    print()
    print(f"| {runs[0].name}, per period | run | heave mean [m] | heave half-range [m] | "
          "pitch [deg] | a2 rms [m] | water on plate, mean [L/m] |")
    print("|---|---|---|---|---|---|---|")
    edges = list(np.arange(1.0, end, 1.0)) + [end]
    for a, b in zip(edges[:-1], edges[1:]):
        if b - a < 0.25:
            continue
        for run, ds in zip(runs, series):
            m = (ds.t_star.values >= a) & (ds.t_star.values < b)
            hv, pv = ds.heave.values[m], ds.pitch_deg.values[m]
            a2 = ds.a2.values[m] if "a2" in ds else np.full(m.sum(), np.nan)
            print(f"| {a:.2f} ≤ t* < {b:.2f} | {run.parent.name} | {hv.mean():+.4f} | "
                  f"{(hv.max() - hv.min()) / 2:.4f} | {pv.min():+.1f} .. {pv.max():+.1f} | "
                  f"{np.sqrt(np.mean(a2 ** 2)):.4f} | {1e3 * ds.overwash_volume.values[m].mean():.1f} |")


def resolution_figure(runs: tuple[Path, Path], figdir: Path, t_star_max: float) -> None:
    """Heave, pitch, mode 2 and the water on the plate of the two runs overlaid against t*."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for run, style in zip(runs, ("-", "--")):
        ds = _series(run)
        m = ds.t_star.values <= t_star_max
        ts = ds.t_star.values[m]
        label = run.parent.name
        ax[0].plot(ts, ds.heave.values[m], style, label=label)
        ax[1].plot(ts, ds.pitch_deg.values[m], style, label=label)
        if "a2" in ds:
            ax[2].plot(ts, ds.a2.values[m], style, label=label)
        ax[3].plot(ts, 1e3 * ds.overwash_volume.values[m], style, label=label)
    for a, what in zip(ax, ("heave [m]", "pitch [deg]", "a2 [m]", "water on plate [L/m]")):
        a.set_ylabel(what)
    ax[0].legend(fontsize=8)
    ax[3].set_xlabel("t* = (t - t0)/T")
    fig.suptitle(f"{runs[0].name}: {runs[0].parent.name} against {runs[1].parent.name}")
    fig.tight_layout()
    figdir.mkdir(parents=True, exist_ok=True)
    fig.savefig(figdir / f"plate_{runs[0].name}_resolution.png", dpi=100)
    plt.close(fig)


COMPARED = [("heave amplitude [m]", lambda r: r["heave_amp"]),
            ("pitch min [deg]", lambda r: r["pitch_range"][0]),
            ("pitch max [deg]", lambda r: r["pitch_range"][1]),
            ("heave period / T", lambda r: r["heave_period"] / r["period"]),
            ("a1 rms [m]", lambda r: r.get("a1_rms", np.nan)),
            ("a2 rms [m]", lambda r: r.get("a2_rms", np.nan)),
            ("a2 mean [m]", lambda r: r.get("a2_mean", np.nan)),
            ("water on plate, mean [L/m]", lambda r: 1e3 * r["overwash_mean"]),
            ("wet fraction, mean", lambda r: r["wet_mean"])]


def compare(rows: list[dict], others: list[dict]) -> None:
    """Each case's measures in the main run folder beside those in the second (two resolutions)."""
    for r, o in zip(rows, others):
        if "heave_amp" not in r or "heave_amp" not in o:
            print(f"{r['name']}: no whole period in one of the two runs, not compared")
            continue
        print()
        print(f"| {r['name']} | dx = {r.get('dx', '?')} m | dx = {o.get('dx', '?')} m | change |")
        print("|---|---|---|---|")
        for what, get in COMPARED:
            x, y = get(r), get(o)
            change = f"{100 * (y / x - 1):+.0f} %" if x and np.isfinite(x) and np.isfinite(y) else "-"
            print(f"| {what} | {x:.4g} | {y:.4g} | {change} |")


def _rel(x: float, ref: float) -> str:
    return f"{x:.3f} ({100 * (x / ref - 1):+.0f} %)"


def findings(rows: list[dict]) -> None:
    """The paper's statements (ERRATA.md) beside what these runs show, one line each."""
    by = {r["name"]: r for r in rows if "heave_amp" in r}
    lines: list[tuple[str, str, str, bool | None]] = []  # None: shown, not judged
    amps_ok = []
    for T in ("1.5", "1.2"):
        ref = PAPER[T]["heave"]
        soft, stiff = by.get(f"plate_T{T}_E25MPa"), by.get(f"plate_T{T}_E2.5GPa")
        for r in (soft, stiff):
            if r is None:
                continue
            ok = abs(r["heave_amp"] / ref - 1) <= 0.2
            amps_ok.append(ok)
            lines.append((f"{r['name']}: heave amplitude [m]", f"~{ref}", _rel(r["heave_amp"], ref), ok))
            lines.append((f"{r['name']}: heave period / T", "1", f"{r['heave_period'] / float(T):.2f}",
                          abs(r["heave_period"] / float(T) - 1) < 0.1))
            if T == "1.5":
                lo, hi = r["pitch_range"]
                plo, phi = PAPER[T]["pitch_range"]
                span = (hi - lo) / (phi - plo)
                ok = abs(span - 1) <= 0.2
                amps_ok.append(ok)
                lines.append((f"{r['name']}: pitch range [deg]", f"{plo:+.0f} .. {phi:+.0f} (span {phi - plo:.0f})",
                              f"{lo:+.1f} .. {hi:+.1f} (span {hi - lo:.1f}, {100 * (span - 1):+.0f} %)", ok))
                lines.append((f"{r['name']}: heave range [m]", "-0.10 .. +0.14",
                              f"{r['heave_range'][0]:+.3f} .. {r['heave_range'][1]:+.3f}", None))
                lines.append((f"{r['name']}: pitch lags heave [periods]", "> 0",
                              f"{r['pitch_lag_periods']:+.2f}", r["pitch_lag_periods"] > 0))
                lo, hi = r.get("a2_extremes", (np.nan, np.nan))
                lines.append((f"{r['name']}: dominant mode; a2 mean, extremes [m], time a2 < 0",
                              "a2, mostly negative",
                              f"{r.get('dominant_mode')}; {r.get('a2_mean', np.nan):+.4f}, {lo:+.4f} .. {hi:+.4f}, "
                              f"{100 * r.get('a2_negative_fraction', np.nan):.0f} %",
                              # a mean within a tenth of the rms is no sign either way
                              r.get("dominant_mode") == "a2"
                              and r.get("a2_mean", 0) < -0.1 * r.get("a2_rms", np.inf)))
                lines.append((f"{r['name']}: water on front / back half [L/m]", "front > back",
                              f"{1e3 * r.get('overwash_front', np.nan):.2f} / {1e3 * r.get('overwash_back', np.nan):.2f}",
                              r.get("overwash_front", 0) > r.get("overwash_back", np.inf)))
            else:
                lines.append((f"{r['name']}: time with pitch > 0", "mostly", f"{100 * r['pitch_positive_fraction']:.0f} %",
                              r["pitch_positive_fraction"] > 0.5))
                lo, hi = r.get("a2_extremes", (np.nan, np.nan))
                big = max(abs(lo), abs(hi))
                lines.append((f"{r['name']}: a2 changes sign (min, max) [m]", "yes", f"{lo:+.4f}, {hi:+.4f}",
                              lo < -0.25 * big and hi > 0.25 * big))
        if soft and stiff:
            ratio = stiff["a2_rms"] / soft["a2_rms"]
            lines.append((f"T = {T} s: a2 rms 2.5 GPa / 25 MPa", "< 1 (falls with stiffness)", f"{ratio:.2f}", ratio < 1))
            if T == "1.5":
                lines.append((f"T = {T} s: water on plate 2.5 GPa vs 25 MPa [L/m]", "more on the stiffer",
                              f"{1e3 * stiff['overwash_mean']:.2f} vs {1e3 * soft['overwash_mean']:.2f}",
                              stiff["overwash_mean"] > soft["overwash_mean"]))
            else:
                ts = stiff["first_submerged_t_star"]
                lines.append((f"T = {T} s: 2.5 GPa plate first fully wet at t*", "<= 5", f"{ts:.2f}", ts <= 5))
    for E in ("25MPa", "2.5GPa"):
        a, b = by.get(f"plate_T1.5_E{E}"), by.get(f"plate_T1.2_E{E}")
        if a and b and "a1_rms" in a and "a1_rms" in b:
            ra, rb = a["a1_rms"] / a["a2_rms"], b["a1_rms"] / b["a2_rms"]
            lines.append((f"E = {E}: a1/a2 rms, T = 1.2 vs 1.5 s", "mode 1 more evident at T = 1.2 s",
                          f"{rb:.2f} vs {ra:.2f}", rb > ra))
    if not lines:
        return
    print()
    print("| finding | paper | here | same |")
    print("|---|---|---|---|")
    for what, paper, here, ok in lines:
        print(f"| {what} | {paper} | {here} | {'-' if ok is None else 'yes' if ok else 'NO'} |")
    judged = [ok for *_, ok in lines if ok is not None]
    print(f"plate_amplitudes_within_20pct={all(amps_ok)}")
    print(f"plate_findings_same={sum(judged)}/{len(judged)}")


if __name__ == "__main__":
    sys.exit(main())
