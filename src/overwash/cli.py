"""The `overwash` command line: run a case, print wave-maker theory."""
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
):
    """Run a case and write its run directory."""
    from .case import CaseError, load_case
    from .simulation import RunStopped, Simulation, new_run_dir

    path = case if case is not None else default_case_path()
    try:
        c = load_case(path, overrides={"resolution.dx": dx, "time.end_time": end_time})
    except CaseError as exc:
        _fail(str(exc))
    run_dir = out if out is not None else new_run_dir(Path("runs"), c.name)
    try:
        sim = Simulation(c, run_dir, progress=progress)
    except ValueError as exc:
        _fail(f"{path}: geometry: {exc}")
    typer.echo(f"case {c.name}: {sim.particles.n} particles ({sim.particles.n_fluid} fluid), "
               f"dx = {c.resolution.dx} m -> {run_dir}")
    try:
        s = sim.run()
    except RunStopped as exc:
        _fail(f"run stopped: {exc}", exc.exit_code)
    except KeyboardInterrupt:
        sim.write_timeseries()
        _fail("interrupted; output up to now is in " + str(run_dir), 130)
    typer.echo(f"done: {s.steps} steps to t = {s.time:.3f} s in {s.wall_time:.1f} s "
               f"({s.particle_steps_per_s:.3g} particle-steps/s, mean dt {s.mean_dt:.2e} s, "
               f"mean PPE iterations {s.mean_iterations:.1f}); output in {run_dir}")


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
