"""The `overwash` command line: run and resume cases, look at results, validate, theory.

Exit statuses (docs/guide.md): 0 done, 2 bad input, 3 diverged (non-finite values or a pressure
solve that did not converge), 4 too many particles left the domain, 5 the time step collapsed,
130 SIGINT and 143 SIGTERM (a checkpoint was written first; `overwash resume` continues).
"""
from __future__ import annotations

import sys
from importlib.resources import files
from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="ISPH wave basin with a floating elastic plate and overwash.")


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def default_case_path() -> Path:
    return Path(str(files("overwash") / "data" / "default.toml"))


@app.command()
def run(
    case: Optional[Path] = typer.Argument(None, help="case file (TOML); default: the built-in first case"),
    dx: Optional[float] = typer.Option(None, "--dx", help="particle spacing [m], overrides the case"),
    end_time: Optional[float] = typer.Option(None, "--end-time", help="end time [s], overrides the case"),
    out: Optional[Path] = typer.Option(None, "--out", help="run directory (default: runs/<case name>)"),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="show a progress bar"),
    device: Optional[str] = typer.Option(
        None, "--device", help="cpu or cuda: where the particle passes run (overrides solver.device)"),
):
    """Run a case and write its run directory."""
    from .case import CaseError, load_case
    from .simulation import Simulation, new_run_dir

    path = case if case is not None else default_case_path()
    try:
        c = load_case(path, overrides={"resolution.dx": dx, "time.end_time": end_time,
                                       "solver.device": device})
    except CaseError as exc:
        _fail(str(exc))
    _check_device(c.solver.device)
    run_dir = out if out is not None else new_run_dir(Path("runs"), c.name)
    from .backends import DeviceUnavailable

    try:
        sim = Simulation(c, run_dir, progress=progress)
    except DeviceUnavailable as exc:
        _fail(str(exc))
    except ValueError as exc:
        _fail(f"{path}: geometry: {exc}")
    typer.echo(f"case {c.name}: {sim.particles.n} particles ({sim.particles.n_fluid} fluid), "
               f"dx = {c.resolution.dx} m -> {run_dir}")
    _run_to_end(sim)


def _check_device(device: str) -> None:
    """One line and exit 2 where the case asks for a device this machine does not have."""
    from .backends import cuda_status

    if device == "cuda":
        why = cuda_status()
        if why is not None:
            _fail(f"solver.device: 'cuda' cannot run here: {why}; use --device cpu")


def _run_to_end(sim, end_time: float | None = None) -> None:
    from .simulation import RunStopped

    try:
        s = sim.run(end_time)
    except RunStopped as exc:
        _fail(f"run stopped: {exc}", exc.exit_code)
    except KeyboardInterrupt:  # a second Ctrl-C: no checkpoint, but the time series
        sim.write_timeseries()
        _fail("interrupted; output up to now is in " + str(sim.run_dir), 130)
    typer.echo(f"done: {s.steps} steps to t = {s.time:.3f} s in {s.wall_time:.1f} s "
               f"({s.particle_steps_per_s:.3g} particle-steps/s, mean dt {s.mean_dt:.2e} s, "
               f"mean PPE iterations {s.mean_iterations:.1f}); output in {sim.run_dir}")


@app.command()
def resume(
    run_dir: Path = typer.Argument(..., help="run directory with checkpoints/"),
    end_time: Optional[float] = typer.Option(None, "--end-time", help="new end time [s] (default: the case's)"),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="show a progress bar"),
    device: Optional[str] = typer.Option(
        None, "--device", help="cpu or cuda: where the particle passes run from here on "
        "(default: the run's solver.device)"),
):
    """Continue a run from its newest valid checkpoint, appending to its output."""
    from .backends import DeviceUnavailable
    from .case import CaseError
    from .checkpoint import CheckpointError
    from .simulation import Simulation

    if not run_dir.is_dir():
        _fail(f"{run_dir}: not a run directory")
    if end_time is not None and not end_time > 0:
        _fail(f"--end-time: must be positive, got {end_time}")
    if device is not None:
        if device not in ("cpu", "cuda"):
            _fail(f"--device: must be 'cpu' or 'cuda', got {device!r}")
        _check_device(device)
    try:
        sim = Simulation.resume(run_dir, end_time=end_time, progress=progress,
                                overrides=None if device is None else {"solver.device": device})
    except (CheckpointError, CaseError, DeviceUnavailable) as exc:
        # DeviceUnavailable: a run made with solver.device = 'cuda', resumed without --device
        # on a machine without a GPU
        _fail(str(exc))
    end = sim.case.time.end_time
    if sim.t >= end - 1e-12:
        typer.echo(f"nothing to do: the run is at t = {sim.t:.6g} s, end time {end:g} s "
                   f"(use --end-time to go further)")
        return
    typer.echo(f"case {sim.case.name}: resuming at t = {sim.t:.6g} s, step {sim.iteration}, "
               f"to t = {end:g} s -> {run_dir}")
    _run_to_end(sim)


@app.command()
def info(run_dir: Path = typer.Argument(..., help="run directory")):
    """Print a run's case, progress, last checkpoint and guard state."""
    from .results import RunError, info_text

    try:
        typer.echo(info_text(run_dir))
    except RunError as exc:
        _fail(str(exc))


@app.command()
def plot(run_dir: Path = typer.Argument(..., help="run directory"),
         dpi: int = typer.Option(100, "--dpi", help="resolution of the PNG files")):
    """Draw the gauge/probe time series and particle snapshots as PNG files in RUN/figures/."""
    from .results import RunError, plot_run

    if dpi < 10:
        _fail(f"--dpi: must be at least 10, got {dpi}")
    try:
        paths = plot_run(run_dir, dpi=dpi)
    except RunError as exc:
        _fail(str(exc))
    for p in paths:
        typer.echo(str(p))


@app.command()
def animate(run_dir: Path = typer.Argument(..., help="run directory"),
            colour: str = typer.Option("speed", "--colour", help="'speed' or 'pressure'"),
            fps: int = typer.Option(10, "--fps", help="frames per second")):
    """Write an MP4 (GIF where no ffmpeg is installed) of the particle snapshots."""
    from .results import RunError, animate_run

    if colour not in ("speed", "pressure"):
        _fail(f"--colour: must be 'speed' or 'pressure', got {colour!r}")
    if fps < 1:
        _fail(f"--fps: must be at least 1, got {fps}")
    try:
        path = animate_run(run_dir, colour=colour, fps=fps)
    except RunError as exc:
        _fail(str(exc))
    typer.echo(str(path))


@app.command()
def sweep(
    sweep_file: Path = typer.Argument(..., help="sweep file (TOML): a base case and parameter lists"),
    out: Optional[Path] = typer.Option(None, "--out", help="sweep directory (default: runs/sweeps/<name>)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="address of a running Dask scheduler (default: a LocalCluster)"),
    workers: Optional[int] = typer.Option(None, "--workers", help="LocalCluster workers (default: cores / threads per member)"),
    threads: int = typer.Option(1, "--threads-per-member", help="Numba threads of each member"),
):
    """Run every member of a sweep on Dask (resumable); write summary.nc and summary.csv."""
    from .sweep import SweepError, load_sweep, run_sweep

    if workers is not None and workers < 1:
        _fail(f"--workers: must be at least 1, got {workers}")
    if threads < 1:
        _fail(f"--threads-per-member: must be at least 1, got {threads}")
    try:
        sw = load_sweep(sweep_file)
        d = run_sweep(sw, out if out is not None else Path("runs") / "sweeps" / sw.name,
                      scheduler=scheduler, workers=workers, threads_per_member=threads,
                      log=typer.echo)
    except SweepError as exc:
        _fail(str(exc))
    except ImportError as exc:
        _fail(f"sweeps need Dask: pip install 'overwash[sweep]' ({exc})")
    import csv

    with open(d / "summary.csv") as f:
        states = [r["state"] for r in csv.DictReader(f)]
    typer.echo(f"summary: {d / 'summary.nc'}, {d / 'summary.csv'}; "
               f"{states.count('finished')} of {len(states)} members finished")
    if states.count("finished") != len(states):
        raise typer.Exit(1)


@app.command()
def validate(
    quick: bool = typer.Option(False, "--quick", help="coarse version (dx = 0.05 m, about a minute) with wider tolerances"),
    out: Path = typer.Option(Path("runs/validation"), "--out", help="where the validation runs go"),
):
    """Run the validation checks and print one table; exit 0 only if every check passes."""
    from .simulation import RunStopped
    from .validate import format_table, run_validation

    try:
        checks = run_validation(out / ("quick" if quick else "full"), quick=quick,
                                log=lambda m: typer.echo(m, err=True))
    except RunStopped as exc:
        _fail(f"a validation run stopped: {exc}", 1)
    typer.echo(format_table(checks))
    if not all(c.passed for c in checks):
        raise typer.Exit(1)


@app.command()
def theory(
    period: float = typer.Option(..., "--period", help="wave period T [s]"),
    depth: float = typer.Option(..., "--depth", help="still-water depth d [m]"),
    stroke: float = typer.Option(..., "--stroke", help="piston amplitude S [m]"),
    gravity: float = typer.Option(9.81, "--gravity", help="g [m/s^2]"),
    height: Optional[float] = typer.Option(None, "--height", help="measured wave height H for the nonlinear wavelength [m]"),
):
    """Linear wave-maker theory (Eqs. 4-5) and the Fenton stream-function wavelength."""
    from .theory import format_theory, wave_theory

    for name, v in (("--period", period), ("--depth", depth), ("--gravity", gravity)):
        if not v > 0:
            _fail(f"{name}: must be positive, got {v}")
    if stroke < 0:
        _fail(f"--stroke: must not be negative, got {stroke}")
    if height is not None and not height > 0:
        _fail(f"--height: must be positive, got {height}")
    typer.echo(format_theory(wave_theory(period, depth, stroke, g=gravity, height=height)))


@app.command()
def modes(
    n: int = typer.Option(6, "--n", help="number of elastic modes"),
    length: float = typer.Option(1.0, "--length", help="plate length 2L [m]"),
    E: Optional[float] = typer.Option(None, "--E", help="Young's modulus [Pa]"),
    thickness: Optional[float] = typer.Option(None, "--thickness", help="plate thickness 2H [m]"),
    density: Optional[float] = typer.Option(None, "--density", help="plate density [kg/m^3]"),
):
    """Free-free beam modes of the plate (Appendix A): lambda_n L, lambda_n, dry frequencies."""
    from .bodies.plate_cli import modes_report

    if n < 1:
        _fail(f"--n: must be at least 1, got {n}")
    for name, v in (("--length", length), ("--E", E), ("--thickness", thickness), ("--density", density)):
        if v is not None and not v > 0:
            _fail(f"{name}: must be positive, got {v}")
    try:
        typer.echo(modes_report(n=n, length=length, E=E, thickness=thickness, density=density))
    except ValueError as exc:
        _fail(str(exc))


def main():  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
