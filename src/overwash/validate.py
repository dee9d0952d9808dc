"""The project's validation checks, shared by `overwash validate` and the scripts in validation/.

Two families:

- still water (cases still_water): hydrostatic pressure at the bottom and its gradient, a
  quiet tank (largest speed), no particle lost;
- waves (small stroke S = 0.01 m, in the paper's basin with its flat part lengthened from 5 m
  to 8 m): amplitude A and wavelength lambda at the gauges against linear piston wave-maker
  theory (Eqs. 4-5).

`overwash validate` runs them at the documented resolution (dx = 0.02 m for still water,
dx = 0.01 m for the waves, about an hour here); `--quick` runs the same checks at dx = 0.05 m
with tolerances widened to what that resolution can honestly deliver (see QUICK below and
docs/validation.md): it is a smoke test that the solver and the measuring chain still agree
with theory to within coarse-resolution errors, not a convergence claim.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

DEPTH = 1.0
BEACH_TOE = 5.0  # the paper's basin
# Measuring gauges: from 1 m (one depth) on, clear of the paddle's evanescent modes. In the
# paper's basin a reflection from the beach toe can reach x = 2.5 m before one whole period of
# the T = 1.5 s wave has passed it after the front; the small-amplitude cases lengthen the flat
# part to 8 m so that three or more whole periods pass six gauges over 2.5 m (λ/dλ from the
# phase slope over 0.75 λ instead of 0.45 λ, over three periods instead of one).
GAUGES = [1.0, 1.5, 2.0, 2.5]
GAUGES_LONG = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5]
WAVE_CASES = {
    "wave_T1.2": dict(period=1.2, stroke=0.1, paper=(2.35, 0.187), beach_toe=BEACH_TOE,
                      gauges=GAUGES, stop_at_window_end=False),
    "wave_T1.5": dict(period=1.5, stroke=0.1, paper=(3.38, 0.159), beach_toe=BEACH_TOE,
                      gauges=GAUGES, stop_at_window_end=False),
    "wave_T1.2_small": dict(period=1.2, stroke=0.01, paper=None, beach_toe=8.0,
                            gauges=GAUGES_LONG, stop_at_window_end=True),
    "wave_T1.5_small": dict(period=1.5, stroke=0.01, paper=None, beach_toe=8.0,
                            gauges=GAUGES_LONG, stop_at_window_end=True),
}


@dataclass
class Settings:
    still_dx: float
    still_end: float
    wave_dx: float
    wave_cases: tuple[str, ...]
    stop_at_window_end: bool  # end the wave runs when the measuring window ends
    tol_bottom: float  # |p_bottom / (rho g d) - 1|
    tol_slope: float  # |slope / (rho g) - 1|
    tol_speed: float  # max speed / sqrt(g d)
    tol_lambda: float  # |lambda / lambda_linear - 1|
    tol_amplitude: float  # |A / A_linear - 1|


# The documented full checks (docs/validation.md). The amplitude target is 2 % against linear
# theory for the simulated fluid, i.e. with the viscous decay of the case's nu between paddle
# and gauges (theory.progressive_wave_damping; the table of waves.py gives the error against
# both, with and without the decay).
FULL = Settings(0.02, 5.0, 0.01, ("wave_T1.5_small", "wave_T1.2_small"), False,
                0.015, 0.015, 0.01, 0.02, 0.02)
# Quick (CI): dx = 0.05 m. Still water: with p = 0 at the water's edge (surface_pressure
# "offset", the default) the bottom pressure is exact but for noise (p = 0 on the surface
# particles would put it dx/(2d) = 2.5 % low); 1 % allowed. Waves: 20 particles
# over the depth and H/dx = 0.65-0.76 for the S = 0.01 m waves, far below the H/dx > 5 that SPH
# wave studies need for the height; the gauges then read the surface to a fraction of a
# spacing, with noise. At dx = 0.03-0.05 m the errors in A and lambda scatter widely and do
# not converge monotonically (docs/validation.md): at this resolution the
# check can only say "a wave of about the right height and phase speed", so the tolerances are
# 25 % on A and 10 % on lambda. It catches a broken wave maker, solver or gauge, nothing finer.
QUICK = Settings(0.05, 1.5, 0.05, ("wave_T1.5_small", "wave_T1.2_small"), True,
                 0.01, 0.02, 0.01, 0.10, 0.25)


@dataclass
class Check:
    name: str
    measured: float
    reference: float
    tolerance: str
    passed: bool


def run_keeping_output(sim) -> tuple[bool, str]:
    """Run a validation's simulation to its end: (True, "") or, where a guard stopped it,
    (False, why) with its time series written, so that the script can still measure them."""
    from .guards import RunStopped

    try:
        sim.run()
    except RunStopped as exc:
        sim.write_timeseries()
        return False, str(exc)
    return True, ""


def case_path(name: str) -> Path:
    """A validation case shipped with the package (identical to cases/<name>.toml)."""
    return Path(str(files("overwash") / "data" / f"{name}.toml"))


# -- still water ----------------------------------------------------------------------------
STILL_GAUGES = [0.2, 0.6, 1.0, 1.4, 1.8]  # x of the level gauges in the 2 m tank [m]


def still_water(dx: float, end_time: float, out: Path, progress: bool = False,
                viscosity: float | None = None, sample_interval: float = 0.5,
                overrides: dict | None = None) -> dict:
    """Run the still-water tank and measure: the largest fluid speed at every sample_interval,
    the mean level of five gauges against its start over the whole run, hydrostatics at the
    end (the probes' mean over the last 0.5 s: pressure noise is high-frequency), particles
    lost. viscosity: fluid.viscosity for the run (default: the case's); overrides: more case
    settings (dotted keys)."""
    from .case import load_case
    from .simulation import Simulation

    ov = {"resolution.dx": dx, "time.end_time": end_time, "output.gauges": STILL_GAUGES}
    if viscosity is not None:
        ov["fluid.viscosity"] = viscosity
    ov.update(overrides or {})
    case = load_case(case_path("still_water"), overrides=ov)
    sim = Simulation(case, out, progress=progress)
    n0 = sim.particles.n_fluid
    p = sim.particles
    nf = p.n_fluid
    speeds = []
    k = 1
    while sim.t < end_time - 1e-9:
        sim.run(end_time=min(k * sample_interval, end_time))
        speeds.append(float(np.sqrt((p.vel[:nf] ** 2).sum(axis=1)).max()))
        k += 1
    rho, g = case.fluid.density, case.fluid.gravity
    d = sim.still_level
    t, eta, pr, _ = sim.probes.as_arrays()
    last = t >= t[-1] - 0.5
    probes = sim.probes.points
    p_mean = np.nanmean(pr[last], axis=0)
    p_theory = rho * g * (d - probes[:, 1])
    bottom = int(np.argmin(probes[:, 1]))
    slope, _ = np.polyfit(probes[:, 1], p_mean, 1)
    level = np.nanmean(eta, axis=1)
    speed = max(speeds)
    return dict(dx=dx, end_time=sim.t, n_fluid=nf, viscosity=case.fluid.viscosity,
                lost=int(n0 - inside_tank(p, 2.0)),
                bottom_pressure=float(p_mean[bottom]), bottom_theory=float(p_theory[bottom]),
                bottom_rel_error=float(p_mean[bottom] / p_theory[bottom] - 1),
                profile_slope=float(-slope), rho_g=rho * g,
                profile_slope_rel_error=float(-slope / (rho * g) - 1),
                profile_max_rel_error=float(np.max(np.abs(p_mean / p_theory - 1))),
                max_speed=speed, max_speed_over_sqrt_gd=speed / math.sqrt(g * d),
                speed_samples=speeds, sample_interval=sample_interval,
                level_max_change=float(np.nanmax(np.abs(level - level[0]))),
                level_max_change_over_dx=float(np.nanmax(np.abs(level - level[0])) / dx),
                gauge_max_change=float(np.nanmax(np.abs(eta - eta[0]))))


def still_water_checks(r: dict, s: Settings) -> list[Check]:
    return [
        Check("still water: bottom pressure [Pa]", r["bottom_pressure"], r["bottom_theory"],
              f"{100 * s.tol_bottom:g} %", abs(r["bottom_rel_error"]) <= s.tol_bottom),
        Check("still water: dp/dy / (rho g)", r["profile_slope"] / r["rho_g"], 1.0,
              f"{100 * s.tol_slope:g} %", abs(r["profile_slope_rel_error"]) <= s.tol_slope),
        Check("still water: max speed / sqrt(g d)", r["max_speed_over_sqrt_gd"], 0.0,
              f"< {s.tol_speed:g}", r["max_speed_over_sqrt_gd"] <= s.tol_speed),
        Check("still water: particles lost", r["lost"], 0, "0", r["lost"] == 0),
    ]


# -- waves ----------------------------------------------------------------------------------
def standing_wave_case(dx: float, amplitude: float, end_time: float, viscosity: float,
                       length: float = 1.0, depth: float = 0.5, max_dt: float = 2.5e-3):
    """A closed tank released from rest with eta = a cos(pi x / L): its first standing mode."""
    import json

    from .case import loads_case

    xs = np.linspace(length, 0.0, 201)
    top = [[float(x), float(depth + amplitude * math.cos(math.pi * x / length))] for x in xs]
    poly = [[0.0, 0.0], [length, 0.0]] + top + [[0.0, 0.0]]
    return loads_case(f"""
name = "standing_wave"
description = "first standing mode of a {length} m x {depth} m tank, a = {amplitude} m"
[fluid]
viscosity = {viscosity}
[resolution]
dx = {dx}
[[geometry.fluid]]
polygon = {json.dumps(poly)}
[[geometry.wall]]
polyline = [[0.0, {depth + 0.3}], [0.0, 0.0], [{length}, 0.0], [{length}, {depth + 0.3}]]
solid_side = "right"
[time]
end_time = {end_time}
max_dt = {max_dt}
[output]
gauges = [{0.1 * length}, {0.9 * length}]
probe_interval = 0.01
snapshots = false
""")


def standing_wave(dx: float, amplitude: float, end_time: float, viscosity: float, out: Path,
                  length: float = 1.0, depth: float = 0.5) -> dict:
    """Run the standing wave; fit its decay rate and frequency at the two gauges.

    The gauge records are fitted with c + A exp(-b t) cos(w t + phi) (the two gauges, at x = 0.1 L
    and 0.9 L, are in antiphase; each is fitted and the rates averaged), and compared with linear
    theory, omega^2 = g k tanh(k d), and the laminar viscous decay of
    theory.standing_wave_damping (interior plus no-slip bottom and end walls).
    """
    from scipy.optimize import curve_fit

    from .simulation import Simulation
    from .theory import standing_wave_damping

    case = standing_wave_case(dx, amplitude, end_time, viscosity, length, depth)
    g = case.fluid.gravity
    k = math.pi / length
    omega = math.sqrt(g * k * math.tanh(k * depth))
    t0 = time.perf_counter()
    sim = Simulation(case, out, progress=False)
    sim.run()
    wall = time.perf_counter() - t0
    t, eta, _, _ = sim.probes.as_arrays()

    def model(t, A, b, w, ph, c):
        return A * np.exp(-b * t) * np.cos(w * t + ph) + c

    rates, freqs = [], []
    for gi, x in enumerate(case.output.gauges):
        e = eta[:, gi] - depth
        a0 = amplitude * math.cos(k * x)
        p, _ = curve_fit(model, t, e, p0=[a0, 0.05, omega, 0.0, 0.0], maxfev=20000)
        rates.append(p[1])
        freqs.append(p[2])
    rate, freq = float(np.mean(rates)), float(np.mean(freqs))
    theory_rate = standing_wave_damping(length, depth, viscosity, 1, g)
    period = 2 * math.pi / omega
    return dict(dx=dx, amplitude=amplitude, viscosity=viscosity, end_time=end_time,
                n_fluid=sim.particles.n_fluid, steps=sim.iteration, wall_time=wall,
                decay_rate=rate, decay_rate_theory=theory_rate,
                decay_rel_error=rate / theory_rate - 1,
                loss_per_period=1 - math.exp(-rate * period),
                loss_per_period_theory=1 - math.exp(-theory_rate * period),
                omega=freq, omega_linear=omega, omega_rel_error=freq / omega - 1,
                lost=int(sim.particles.n_fluid - inside_tank(sim.particles, length)))


def inside_tank(p, length: float) -> int:
    """Fluid particles still inside a tank [0, length] (1 cm of slack) with its bottom at 0."""
    nf = p.n_fluid
    x, y = p.pos[:nf, 0], p.pos[:nf, 1]
    return int(((x > -0.01) & (x < length + 0.01) & (y > -0.01)).sum())


def window(period, cg, x_first, x_last, transient_periods, end, beach_toe=BEACH_TOE):
    """Whole periods after the wave front (c_g) plus a transient has passed the farthest gauge
    and before a reflection from the beach toe could return to it."""
    t0 = x_last / cg + transient_periods * period
    t1 = (2 * beach_toe - x_last) / cg
    t1 = min(t1, (2 * beach_toe - x_first) / cg, end)
    n = int(np.floor((t1 - t0) / period))
    if n < 1:
        return t0, t0 + period, 1
    return t1 - n * period, t1, n


def beach_toe(case) -> float:
    """x of the beach toe: the last vertex of the case's wall polylines at the bottom (y = 0)."""
    xs = [x for w in case.geometry.wall for x, y in w.polyline if abs(y) < 1e-12]
    return float(max(xs))


def wave_end_time(name: str, max_end_periods: float | None = None,
                  stop_at_window_end: bool | None = None) -> float:
    """Until a reflection from the beach toe could reach the nearest gauge (the waves run on
    to the beach and break there), or with stop_at_window_end only until the measuring window
    ends (it could reach the farthest one; default: the case's own choice, WAVE_CASES); at
    least to t = 3.5 T, the profile's time."""
    from .theory import group_velocity

    spec = WAVE_CASES[name]
    period = spec["period"]
    if stop_at_window_end is None:
        stop_at_window_end = spec["stop_at_window_end"]
    cg = group_velocity(period, DEPTH)
    x = spec["gauges"][-1] if stop_at_window_end else spec["gauges"][0]
    t_end = max((2 * spec["beach_toe"] - x) / cg + 0.05, 3.5 * period + 0.05)
    if max_end_periods is not None:
        t_end = min(t_end, max(max_end_periods, 3.5) * period + 0.05)
    return t_end


def simulate_wave(name: str, dx: float, out: Path, max_dt: float = 5e-3,
                  max_end_periods: float | None = None, case_file: Path | None = None,
                  viscosity: float | None = None, overrides: dict | None = None,
                  stop_at_window_end: bool | None = None) -> dict:
    """Run one wave case into out/name; snapshots every T/2 (so t = 3.5 T is one of them).
    viscosity: fluid.viscosity for the run (default: the case's, the paper's 1e-3);
    overrides: further case settings, dotted key -> value; stop_at_window_end: see
    wave_end_time."""
    from .case import load_case
    from .simulation import Simulation

    T = WAVE_CASES[name]["period"]
    ov = {"resolution.dx": dx,
          "time.end_time": wave_end_time(name, max_end_periods, stop_at_window_end),
          "time.max_dt": max_dt, "output.gauges": WAVE_CASES[name]["gauges"],
          "output.snapshot_interval": T / 2}
    if viscosity is not None:
        ov["fluid.viscosity"] = viscosity
    ov.update(overrides or {})
    case = load_case(case_file or case_path(name), overrides=ov)
    sim = Simulation(case, out / name, progress=False)
    wall0 = time.perf_counter()
    summary = sim.run()
    return dict(n=sim.particles.n, steps=sim.iteration, wall_time=time.perf_counter() - wall0,
                mean_dt=summary.mean_dt, mean_iterations=summary.mean_iterations)


def snapshot_at(run_dir: Path, t_target: float):
    from .io.vtk import read_pvd, read_vtu

    recs = read_pvd(run_dir / "snapshots" / "particles.pvd")
    t, f = min(recs, key=lambda r: abs(r[0] - t_target))
    pos, data = read_vtu(run_dir / "snapshots" / f)
    return t, pos[:, :2], data


def analyse_wave(name: str, run_dir: Path, transient: float = 1.5):
    """Measure A and lambda from a finished run directory (gauges + the t = 3.5 T snapshot).

    Returns (results, snapshot, case)."""
    import xarray as xr

    from .analysis import (crest_to_trough_amplitude, harmonic_amplitudes, harmonic_fit,
                           wavelength_from_phase, wavelength_from_profile)
    from .case import load_case
    from .probes import surface_elevation
    from .theory import group_velocity, piston_amplitude, progressive_wave_damping, wavelength

    spec = WAVE_CASES[name]
    T = spec["period"]
    case = load_case(run_dir / "case.toml")
    dx = case.resolution.dx
    with xr.open_dataset(run_dir / "timeseries.nc") as ds:
        t = ds["time"].values
        eta = ds["eta"].values
        xs_g = ds["gauge_x"].values
    cg = group_velocity(T, DEPTH)
    toe = beach_toe(case)
    w0, w1, nper = window(T, cg, xs_g[0], xs_g[-1], transient, t[-1], toe)
    amps = [crest_to_trough_amplitude(t, eta[:, g], T, w0, w1) for g in range(len(xs_g))]
    harm = [harmonic_fit(t, eta[:, g], T, w0, w1, trend=True)[0] for g in range(len(xs_g))]
    # the second harmonic, which linear theory leaves out: a piston makes a free one beside
    # the bound one, and their beat moves each gauge's crest-to-trough height off A_1st
    harm2 = [float(harmonic_amplitudes(t, eta[:, g], T, w0, w1, n=3)[1]) for g in range(len(xs_g))]
    lam_phase = wavelength_from_phase(xs_g, t, eta.T, T, w0, w1, trend=True)
    ts, pos, data = snapshot_at(run_dir, 3.5 * T)
    fluid = pos[data["kind"] == 0]
    xs = np.arange(0.5, 6.5, dx / 2)
    profile = np.array([surface_elevation(fluid, x, dx, case.h, case.resolution.kernel)
                        for x in xs]) - DEPTH
    lam_profile = wavelength_from_profile(xs, np.nan_to_num(profile), crossings="both")
    res = dict(name=name, period=T, stroke=spec["stroke"], dx=dx, window=(w0, w1, nper),
               amplitudes=amps, A=float(np.mean(amps)), A_harmonic=float(np.mean(harm)),
               first_harmonic=harm, second_harmonic=harm2,
               lam_phase=lam_phase, lam_profile=lam_profile, t_profile=ts,
               beach_toe=toe, gauges=[float(x) for x in xs_g],
               lam_linear=wavelength(T, DEPTH), A_linear=piston_amplitude(T, DEPTH, spec["stroke"]))
    res["err_lam"] = res["lam_phase"] / res["lam_linear"] - 1
    res["err_A"] = res["A"] / res["A_linear"] - 1
    # linear theory with the viscous decay of the case's nu along the gauges (paddle at x = 0)
    kappa = progressive_wave_damping(T, DEPTH, case.fluid.viscosity, case.fluid.gravity)
    res["A_linear_viscous"] = res["A_linear"] * float(np.mean(np.exp(-kappa * np.asarray(xs_g))))
    res["err_A_viscous"] = res["A"] / res["A_linear_viscous"] - 1
    res["err_A_1st"] = res["A_harmonic"] / res["A_linear"] - 1
    res["err_A_1st_viscous"] = res["A_harmonic"] / res["A_linear_viscous"] - 1
    res["viscosity"] = case.fluid.viscosity
    return res, (ts, pos, data), case


def wave_checks(r: dict, s: Settings) -> list[Check]:
    return [
        Check(f"{r['name']}: lambda from gauge phases [m]", r["lam_phase"], r["lam_linear"],
              f"{100 * s.tol_lambda:g} %", abs(r["err_lam"]) <= s.tol_lambda),
        Check(f"{r['name']}: A vs linear theory with viscous decay [m]", r["A"],
              r["A_linear_viscous"], f"{100 * s.tol_amplitude:g} %",
              abs(r["err_A_viscous"]) <= s.tol_amplitude),
    ]


# -- the command ----------------------------------------------------------------------------
def run_validation(out: Path, quick: bool = False, log=print) -> list[Check]:
    s = QUICK if quick else FULL
    out = Path(out)
    checks: list[Check] = []
    t0 = time.perf_counter()
    log(f"still water: dx = {s.still_dx} m, {s.still_end} s ...")
    checks += still_water_checks(still_water(s.still_dx, s.still_end, out / "still_water"), s)
    for name in s.wave_cases:
        t_end = wave_end_time(name, stop_at_window_end=s.stop_at_window_end or None)
        log(f"{name}: dx = {s.wave_dx} m, to t = {t_end:.2f} s ...")
        simulate_wave(name, s.wave_dx, out, stop_at_window_end=s.stop_at_window_end or None)
        res, _, _ = analyse_wave(name, out / name)
        checks += wave_checks(res, s)
    log(f"({time.perf_counter() - t0:.0f} s)")
    return checks


def format_table(checks: list[Check]) -> str:
    rows = [("check", "measured", "reference", "tolerance", "result")]
    rows += [(c.name, f"{c.measured:.5g}", f"{c.reference:.5g}", c.tolerance,
              "pass" if c.passed else "FAIL") for c in checks]
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = ["  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    n_fail = sum(not c.passed for c in checks)
    lines.append(f"{len(checks) - n_fail} of {len(checks)} checks passed")
    return "\n".join(lines)
