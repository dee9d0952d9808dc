"""Looking at a run directory: `overwash info`, `overwash plot`, `overwash animate`.

Figures have a fixed size in pixels (figsize x dpi, no tight bounding box), so that scripts and
tests can rely on it: the time series 1000 x 800, a snapshot 1000 x 500, animation frames
800 x 400 (at the default dpi of 100; the time series height grows with the panels shown).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

TIMESERIES_SIZE = (10.0, 8.0)  # inches; x dpi = pixels
SNAPSHOT_SIZE = (10.0, 5.0)
FRAME_SIZE = (8.0, 4.0)


class RunError(ValueError):
    """Not a (readable) run directory; str() is one line."""


def _require_run(run_dir: Path) -> Path:
    run_dir = Path(run_dir)
    if not (run_dir / "case.toml").is_file():
        raise RunError(f"{run_dir}: not a run directory (no case.toml)")
    return run_dir


def _case(run_dir: Path):
    from .case import CaseError, load_case

    try:
        return load_case(run_dir / "case.toml")
    except CaseError as exc:
        raise RunError(str(exc)) from None


def _snapshots(run_dir: Path) -> list[tuple[float, Path]]:
    from .io.vtk import read_pvd

    pvd = run_dir / "snapshots" / "particles.pvd"
    if not pvd.is_file():
        return []
    try:
        return [(t, pvd.parent / f) for t, f in read_pvd(pvd)]
    except ValueError as exc:
        raise RunError(str(exc)) from None


# -- info -----------------------------------------------------------------------------------
def info_text(run_dir: Path) -> str:
    from .checkpoint import list_checkpoints, read

    run_dir = _require_run(run_dir)
    case = _case(run_dir)
    st = {}
    if (run_dir / "status.json").is_file():
        try:
            st = json.loads((run_dir / "status.json").read_text())
        except (OSError, ValueError):
            st = {}
    end = case.time.end_time
    t = st.get("t")
    lines = [f"run      {run_dir}",
             f"case     {case.name}: {case.description}".rstrip(": "),
             f"         dx = {case.resolution.dx} m, end time {end:g} s"]
    if t is None:
        lines.append("progress unknown (no status.json: not started, or written by an older version)")
    else:
        pct = 100.0 * t / end if end > 0 else 0.0
        lines.append(f"progress t = {t:.6g} / {end:g} s ({pct:.1f} %), {st.get('steps', 0)} steps, "
                     f"state {st.get('state', '?')}"
                     + (f", exit status {st['exit_code']}" if st.get("exit_code") is not None else ""))
        if st.get("message"):
            lines.append(f"         {st['message']}")
    files = list_checkpoints(run_dir)
    if not files:
        lines.append("checkpoint none" + ("" if case.output.checkpoint_interval else
                                          " (output.checkpoint_interval is not set)"))
    else:
        for f in reversed(files):
            try:
                a = read(f)["attrs"]
            except Exception as exc:  # noqa: BLE001 - report and look at the next one
                lines.append(f"checkpoint {f.name}: damaged ({str(exc)[:60]}), skipped by resume")
                continue
            lines.append(f"checkpoint {f.name}: t = {a['t']:.6g} s, step {a['iteration']} "
                         f"({a['reason']}); {len(files)} kept")
            break
    g = st.get("guards")
    if g:
        lines.append(f"guards   {g['state']}; {g['removed_particles']} particles removed "
                     f"(limit {g['escape_limit']}), checked every {g['check_interval']} steps "
                     f"(last at step {g['last_check_step']}), min_dt {g['min_dt']}")
    snaps = _snapshots(run_dir)
    lines.append(f"output   {len(snaps)} snapshots"
                 + (f" (last t = {snaps[-1][0]:.4g} s)" if snaps else "")
                 + f", {st.get('probe_samples', '?')} probe samples")
    return "\n".join(lines)


# -- plot -----------------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_timeseries(run_dir: Path, path: Path, dpi: int = 100) -> Path:
    import xarray as xr

    plt = _pyplot()
    nc = run_dir / "timeseries.nc"
    if not nc.is_file():
        raise RunError(f"{run_dir}: no timeseries.nc (the run has not written output yet)")
    with xr.open_dataset(nc) as ds:
        t = ds["time"].values
        eta = ds["eta"].values
        pr = ds["pressure"].values
        px = ds["paddle_x"].values
        gx = ds["gauge_x"].values
        probe_x, probe_y = ds["probe_x"].values, ds["probe_y"].values
    fig, axes = plt.subplots(3, 1, figsize=TIMESERIES_SIZE, sharex=True)
    for g in range(eta.shape[1]):
        axes[0].plot(t, eta[:, g], lw=1, label=f"x = {gx[g]:g} m")
    axes[0].set_ylabel("eta [m]")
    axes[0].set_title(f"{run_dir.name}: wave gauges")
    for k in range(pr.shape[1]):
        axes[1].plot(t, pr[:, k], lw=1, label=f"({probe_x[k]:g}, {probe_y[k]:g}) m")
    axes[1].set_ylabel("pressure [Pa]")
    axes[1].set_title("pressure probes")
    if np.isfinite(px).any():
        axes[2].plot(t, px, lw=1, color="k")
    axes[2].set_ylabel("paddle x [m]")
    axes[2].set_xlabel("t [s]")
    for ax in axes[:2]:
        if ax.lines:
            ax.legend(fontsize=7, loc="upper right")
        else:
            ax.text(0.5, 0.5, "none in this case", transform=ax.transAxes, ha="center")
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_plate(run_dir: Path, path: Path, dpi: int = 100, log: str = "plate") -> Path:
    """A plate's log (<log>.nc): heave and pitch, the largest bending stress, and the surface
    stress along the plate against time."""
    import xarray as xr

    plt = _pyplot()
    with xr.open_dataset(run_dir / f"{log}.nc") as ds:
        t, heave, pitch = ds["time"].values, ds["heave"].values, ds["pitch_deg"].values
        s, sig = ds["plate_s"].values, ds["bending_stress"].values
        sig_max, s_max = ds["max_stress"].values, ds["max_stress_s"].values
    fig, axes = plt.subplots(3, 1, figsize=TIMESERIES_SIZE, sharex=True)
    axes[0].plot(t, 1e3 * heave, lw=1, label="heave [mm]")
    axes[0].plot(t, pitch, lw=1, label="pitch [deg]")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"{run_dir.name}: {log.replace('_', ' ')}")
    axes[1].plot(t, 1e-6 * sig_max, lw=1, color="k")
    axes[1].set_ylabel("largest bending\nstress [MPa]")
    lim = float(np.nanmax(np.abs(sig), initial=0.0)) * 1e-6 or 1.0
    mesh = axes[2].pcolormesh(t, s, 1e-6 * sig.T, cmap="RdBu_r", vmin=-lim, vmax=lim,
                              shading="nearest", rasterized=True)
    axes[2].plot(t, s_max, ".", ms=2, color="k", label="largest |stress|")
    fig.colorbar(mesh, ax=axes[2], label="stress, bottom face [MPa]", orientation="horizontal",
                 fraction=0.08, pad=0.25)
    axes[2].set_ylabel("s along the plate [m]")
    axes[2].set_xlabel("t [s]")
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _plate_logs(run_dir: Path) -> list[str]:
    """The plate logs of a run: plate, or plate_0, plate_1, ... (several plates, or pieces)."""
    if (run_dir / "plate.nc").is_file():
        return ["plate"]
    return sorted((f.stem for f in run_dir.glob("plate_*.nc")), key=lambda n: int(n.split("_")[1]))


def plot_breakup(run_dir: Path, path: Path, dpi: int = 100) -> Path:
    """Every plate and piece of a run in one figure: the surface bending stress along the tank
    (x) against time, the splits marked; below it each one's largest |stress| and the
    strength."""
    import xarray as xr

    plt = _pyplot()
    case = _case(run_dir)
    strengths = [p.fracture_strength for p in case.geometry.plates if p.fracture_strength]
    fig, axes = plt.subplots(2, 1, figsize=TIMESERIES_SIZE, height_ratios=[3, 1], sharex=False)
    lim = 1e-6 * max(strengths) if strengths else None
    mesh = None
    for name in _plate_logs(run_dir):
        with xr.open_dataset(run_dir / f"{name}.nc") as ds:
            t, s = ds["time"].values, ds["plate_s"].values
            x = ds["plate_x"].values[:, None] + s[None, :] * np.cos(np.radians(ds["pitch_deg"].values))[:, None]
            sig = 1e-6 * ds["bending_stress"].values
            if lim is None:
                lim = float(np.nanmax(np.abs(sig), initial=0.0)) or 1.0
            if len(t) > 1:
                mesh = axes[0].pcolormesh(x, np.repeat(t[:, None], len(s), axis=1), sig,
                                          cmap="RdBu_r", vmin=-lim, vmax=lim, shading="gouraud",
                                          rasterized=True)
            axes[1].plot(t, 1e-6 * np.abs(ds["max_stress"].values), lw=1, label=name)
    if (run_dir / "splits.csv").is_file():
        rows = [r.split(",") for r in (run_dir / "splits.csv").read_text().splitlines()[1:] if r]
        if rows:
            axes[0].plot([float(r[5]) for r in rows], [float(r[0]) for r in rows], "kx", ms=7,
                         label="split")
            axes[0].legend(fontsize=7, loc="upper right")
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[0], label="stress, bottom face [MPa]")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("t [s]")
    axes[0].set_title(f"{run_dir.name}: bending stress of the plates and their pieces")
    for st in strengths:
        axes[1].axhline(1e-6 * st, color="k", ls="--", lw=1)
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("largest |stress|\n[MPa]")
    if len(axes[1].lines) <= 8:
        axes[1].legend(fontsize=6, loc="upper left", ncol=4)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _fluid_snapshot(vtu: Path):
    from .io.vtk import read_vtu

    pos, data = read_vtu(vtu)
    keep = data["kind"] == 0
    if "removed" in data:
        keep &= data["removed"] == 0
    speed = np.sqrt((data["velocity"][:, :2] ** 2).sum(axis=1))
    return pos[:, :2], keep, speed, data["pressure"], data["kind"]


def plot_snapshot(vtu: Path, t: float, field: str, path: Path, bounds, dpi: int = 100) -> Path:
    plt = _pyplot()
    pos, fluid, speed, pressure, kind = _fluid_snapshot(vtu)
    val = speed if field == "speed" else pressure
    label = "speed [m/s]" if field == "speed" else "pressure [Pa]"
    fig, ax = plt.subplots(figsize=SNAPSHOT_SIZE)
    ax.scatter(pos[~fluid & (kind > 0), 0], pos[~fluid & (kind > 0), 1], s=1, c="0.6")
    v = val[fluid]
    # colour limits from the 1-99 % range: a few fast spray particles would wash it out
    lo, hi = (np.percentile(v, [1, 99]) if len(v) else (0.0, 1.0))
    sc = ax.scatter(pos[fluid, 0], pos[fluid, 1], c=v, s=2, cmap="viridis", vmin=lo,
                    vmax=max(hi, lo + 1e-12))
    fig.colorbar(sc, ax=ax, label=label)
    _frame(ax, bounds)
    ax.set_title(f"t = {t:.3f} s, {field}")
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _frame(ax, bounds):
    xmin, xmax, ymin, ymax = bounds
    pad = 0.05 * (xmax - xmin)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def plot_run(run_dir: Path, dpi: int = 100) -> list[Path]:
    """figures/timeseries.png, plate.png (plate_<i>.png for several, or pieces) where the
    case has plates, breakup.png where plates can break, and, for the last snapshot,
    snapshot_speed.png and _pressure.png."""
    run_dir = _require_run(run_dir)
    case = _case(run_dir)
    out = run_dir / "figures"
    out.mkdir(exist_ok=True)
    paths = [plot_timeseries(run_dir, out / "timeseries.png", dpi)]
    for log in _plate_logs(run_dir):
        paths.append(plot_plate(run_dir, out / f"{log}.png", dpi, log))
    if (run_dir / "splits.csv").is_file():
        paths.append(plot_breakup(run_dir, out / "breakup.png", dpi))
    snaps = _snapshots(run_dir)
    if snaps:
        t, vtu = snaps[-1]
        for field in ("speed", "pressure"):
            paths.append(plot_snapshot(vtu, t, field, out / f"snapshot_{field}.png",
                                       case.domain_bounds(), dpi))
    return paths


# -- animate --------------------------------------------------------------------------------
def animate_run(run_dir: Path, colour: str = "speed", fps: int = 10, dpi: int = 100) -> Path:
    """figures/particles.mp4 where an ffmpeg encoder is installed, else figures/particles.gif."""
    from matplotlib import animation

    plt = _pyplot()
    run_dir = _require_run(run_dir)
    case = _case(run_dir)
    snaps = _snapshots(run_dir)
    if not snaps:
        raise RunError(f"{run_dir}: no particle snapshots to animate (output.snapshots = false?)")
    frames = [(t, *_fluid_snapshot(vtu)) for t, vtu in snaps]
    vals = np.concatenate([(f[3] if colour == "speed" else f[4])[f[2]] for f in frames])
    lo, hi = np.percentile(vals, [1, 99]) if len(vals) else (0.0, 1.0)
    fig, ax = plt.subplots(figsize=FRAME_SIZE)
    _frame(ax, case.domain_bounds())
    t0, pos, fluid, speed, pressure, kind = frames[0]
    walls = ax.scatter(pos[kind > 0, 0], pos[kind > 0, 1], s=1, c="0.6")
    sc = ax.scatter(pos[fluid, 0], pos[fluid, 1], c=(speed if colour == "speed" else pressure)[fluid],
                    s=2, cmap="viridis", vmin=lo, vmax=max(hi, lo + 1e-12))
    fig.colorbar(sc, ax=ax, label="speed [m/s]" if colour == "speed" else "pressure [Pa]")
    title = ax.set_title("")

    def draw(k):
        t, pos, fluid, speed, pressure, kind = frames[k]
        walls.set_offsets(pos[kind > 0])
        sc.set_offsets(pos[fluid])
        sc.set_array((speed if colour == "speed" else pressure)[fluid])
        title.set_text(f"{case.name}: t = {t:.3f} s")
        return sc, walls, title

    anim = animation.FuncAnimation(fig, draw, frames=len(frames), blit=False)
    out = run_dir / "figures"
    out.mkdir(exist_ok=True)
    from .io.atomic import atomic_path

    if animation.FFMpegWriter.isAvailable():
        path, writer = out / "particles.mp4", animation.FFMpegWriter(fps=fps)
    else:
        path, writer = out / "particles.gif", animation.PillowWriter(fps=fps)
    with atomic_path(path) as tmp:
        # matplotlib picks the format from the file name's suffix: keep it on the temp name
        tmp_named = tmp.with_suffix(path.suffix)
        anim.save(tmp_named, writer=writer, dpi=dpi)
        tmp_named.replace(tmp)
    plt.close(fig)
    return path
