"""The case-file schema: one pydantic model per TOML table.

The schema is the single source of defaults (docs/case-reference.md is generated from it).
Tables are in pipeline order: fluid, resolution, geometry, time, solver, output.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationInfo, field_validator, model_validator

# Strict scalars: pydantic's lax mode would turn dx = "0.01" or dx = true into a number, hiding a
# typo in the case file. Strict floats still accept TOML integers (dx = 1 is fine).
Real = Annotated[float, Strict()]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Point = tuple[Real, Real]


class _Strict(BaseModel):
    # Unknown keys are errors: a misspelt key silently ignored is a wrong run.
    # TOML allows inf and nan literals; no field of a case has a use for them.
    model_config = ConfigDict(extra="forbid", validate_default=True, allow_inf_nan=False)


def _segments_cross(p1, p2, q1, q2) -> bool:
    """Proper or touching intersection of segments p1p2 and q1q2."""

    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(v) < 1e-14 else (1 if v > 0 else -1)

    def on_seg(a, b, c):
        return min(a[0], b[0]) - 1e-14 <= c[0] <= max(a[0], b[0]) + 1e-14 and min(
            a[1], b[1]
        ) - 1e-14 <= c[1] <= max(a[1], b[1]) + 1e-14

    o1, o2 = orient(p1, p2, q1), orient(p1, p2, q2)
    o3, o4 = orient(q1, q2, p1), orient(q1, q2, p2)
    if o1 != o2 and o3 != o4:
        return True
    if o1 == 0 and on_seg(p1, p2, q1):
        return True
    if o2 == 0 and on_seg(p1, p2, q2):
        return True
    if o3 == 0 and on_seg(q1, q2, p1):
        return True
    if o4 == 0 and on_seg(q1, q2, p2):
        return True
    return False


def _check_finite(points: list[Point]) -> None:
    for p in points:
        if not all(math.isfinite(c) for c in p):
            raise ValueError(f"point {p} is not finite")


class Fluid(_Strict):
    density: Real = Field(1000.0, gt=0, description="rest density rho [kg/m^3]")
    viscosity: Real = Field(
        1.0e-6,
        ge=0,
        description="kinematic viscosity nu [m^2/s]; real water 1e-6 (the paper used 1e-3)",
    )
    gravity: Real = Field(9.81, ge=0, description="gravitational acceleration g [m/s^2], acting in -y")
    turbulence: Literal["laminar", "smagorinsky"] = Field(
        "laminar",
        description="'smagorinsky': add the eddy viscosity (C_s dx)^2 |S| of the sub-particle-scale "
                    "model of SPH breaking-wave codes (Shao & Gotoh 2005, Dalrymple & Rogers 2006) "
                    "to nu, |S| the strain rate; zero at rest and in uniform motion, it stands for "
                    "the turbulence that the particles do not resolve where waves break",
    )
    smagorinsky_constant: Real = Field(
        0.12, gt=0, le=0.5, description="C_s of fluid.turbulence = 'smagorinsky' (0.12 in DualSPHysics)"
    )


class Resolution(_Strict):
    dx: Real = Field(0.01, gt=0, description="particle spacing [m]")
    h_factor: Real = Field(1.2, gt=0.5, le=3.0, description="smoothing length h = h_factor * dx")
    kernel: Literal["sinc5", "wendland_c2"] = Field(
        "sinc5", description="smoothing kernel: the paper's harmonic sinc^5 (Eq. 11) or Wendland C2"
    )


class FluidRegion(_Strict):
    polygon: list[Point] = Field(
        ..., description="closed polygon [[x, y], ...] (last point = first) filled with water at rest"
    )

    @field_validator("polygon")
    @classmethod
    def _closed_simple(cls, pts: list[Point]) -> list[Point]:
        _check_finite(pts)
        if len(pts) < 4:
            raise ValueError("a closed polygon needs at least 3 distinct points plus the closing point")
        if tuple(pts[0]) != tuple(pts[-1]):
            raise ValueError(f"polygon does not close: first point {tuple(pts[0])} != last point {tuple(pts[-1])}")
        ring = pts[:-1]
        n = len(ring)
        # Crossing test first: a symmetric bow-tie has zero signed area, and "crosses itself"
        # is the message that tells the user what is wrong.
        for i in range(n):
            for j in range(i + 1, n):
                if j == i + 1 or (i == 0 and j == n - 1):
                    continue  # adjacent edges share a vertex
                if _segments_cross(ring[i], ring[(i + 1) % n], ring[j], ring[(j + 1) % n]):
                    raise ValueError(f"polygon crosses itself (edges {i} and {j})")
        area2 = sum(ring[i][0] * ring[(i + 1) % n][1] - ring[(i + 1) % n][0] * ring[i][1] for i in range(n))
        if abs(area2) < 1e-14:
            raise ValueError("polygon has zero area")
        return pts


class Wall(_Strict):
    polyline: list[Point] = Field(..., description="fixed wall as an open or closed polyline [[x, y], ...]")
    solid_side: Literal["left", "right"] = Field(
        "right", description="side of the polyline (walking from first to last point) where the solid lies"
    )
    layers: Int | None = Field(
        None, ge=1, le=10, description="wall particle layers; default: enough to fill the kernel support"
    )

    @field_validator("polyline")
    @classmethod
    def _enough_points(cls, pts: list[Point]) -> list[Point]:
        _check_finite(pts)
        if len(pts) < 2:
            raise ValueError("a polyline needs at least 2 points")
        for a, b in zip(pts[:-1], pts[1:]):
            if a == b:
                raise ValueError(f"polyline has a zero-length segment at {tuple(a)}")
        return pts


class Paddle(_Strict):
    """A vertical piston wave maker whose face starts at x (fluid on its right)."""

    x: Real = Field(0.0, description="x of the paddle face at t = 0 [m]")
    bottom: Real = Field(0.0, description="y of the paddle's lower end [m]")
    top: Real = Field(..., description="y of the paddle's upper end [m]")
    layers: Int | None = Field(None, ge=1, le=10, description="particle layers; default fills the kernel support")
    motion: Literal["sinusoidal", "file"] = Field(
        "sinusoidal", description="'sinusoidal': the paper's x = S cos(wt - pi); 'file': a time series"
    )
    stroke: Real = Field(0.1, ge=0, description="S, the displacement amplitude of the sinusoidal motion [m]")
    period: Real = Field(1.5, gt=0, description="period T of the sinusoidal motion [s]")
    file: Path | None = Field(
        None, description="CSV with columns t [s], displacement [m] (motion = 'file'); relative to the case file"
    )

    # Field validators (not a model validator) so the error's location is the offending key,
    # e.g. geometry.paddle.top. Fields validate in declaration order, so info.data already
    # holds bottom / motion; validate_default makes the file check run when file is omitted.
    @field_validator("top")
    @classmethod
    def _top_above_bottom(cls, top: float, info: ValidationInfo) -> float:
        bottom = info.data.get("bottom")
        if bottom is not None and top <= bottom:
            raise ValueError(f"top ({top}) must be above bottom ({bottom})")
        return top

    @field_validator("file")
    @classmethod
    def _file_for_file_motion(cls, file: Path | None, info: ValidationInfo) -> Path | None:
        if info.data.get("motion") == "file" and file is None:
            raise ValueError("motion = 'file' needs file = 'path.csv'")
        return file


class Plate(_Strict):
    """A thin floating elastic plate (Section 3.2 of the paper), made of boundary particles."""

    length: Real = Field(..., gt=0, description="plate length 2L [m]")
    thickness: Real = Field(..., gt=0, description="plate thickness 2H [m]")
    density: Real = Field(..., gt=0, description="plate density rho_p [kg/m^3]")
    youngs_modulus: Real = Field(0.0, ge=0, description="Young's modulus E [Pa] (unused when rigid)")
    x0: Real = Field(..., description="initial x of the plate centre [m]")
    draft: Real | None = Field(
        None, ge=0, description="initial draft [m]; default the floating equilibrium rho_p/rho * thickness"
    )
    fixed: Bool = Field(False, description="hold the plate where it starts (the forces on it are still recorded)")
    modes: Int = Field(6, ge=0, le=20, description="number of elastic modes (Appendix A)")
    rigid: Bool = Field(False, description="a rigid plate: heave and pitch only, no elastic modes")
    surge: Literal["restrained", "free", "spring"] = Field(
        "restrained", description="horizontal motion: held (as in the paper), free, or on a linear spring"
    )
    surge_stiffness: Real = Field(0.0, ge=0, description="spring constant for surge = 'spring' [N/m per m width]")
    damping_ratio: Real = Field(0.0, ge=0, lt=1, description="structural damping ratio of each elastic mode")
    unresolved_mode_damping: Real = Field(
        0.5, ge=0, le=1,
        description="numerical damping ratio that elastic modes too fast for the time step tend to: "
        "zeta = value (w dt)^2 / (1 + (w dt)^2) for a wet mode of frequency w (0 = none; "
        "negligible for modes the step resolves, see docs/numerics.md)",
    )
    coupling: Literal["added_mass", "explicit"] = Field(
        "added_mass",
        description="'added_mass': the added-mass matrix from the pressure solve is moved to the "
        "plate's side (stable for light plates); 'explicit': plain force exchange (diverges for light plates)",
    )
    velocity: Point = Field(
        (0.0, 0.0),
        description="initial velocity (u, v) of the plate [m/s]; u needs surge = 'free' or 'spring'",
    )
    fracture_strength: Real | None = Field(
        None, gt=0,
        description="flexural strength [Pa]: where the surface bending stress |sigma| exceeds it "
        "the plate splits there into two plates (off by default; sea ice: about 0.3-0.7 MPa)",
    )
    min_piece_length: Real | None = Field(
        None, gt=0,
        description="shortest piece a split may leave [m] (default 5 dx): a split nearer an end "
        "is not made",
    )
    restitution: Real = Field(
        0.0, ge=0, le=1,
        description="normal restitution coefficient of the plate's contacts with other plates and "
        "the fixed walls (0: the approach stops, 1: elastic; of two plates the smaller counts)",
    )
    added_mass_interval: Int = Field(10, ge=1, description="most steps between updates of the added-mass matrix")
    added_mass_tolerance: Real = Field(
        0.1, gt=0,
        description="update the added-mass matrix sooner when the wetted plate has changed: when the "
        "norm of a rigid-body column of the pressure solve's sensitivity B has changed by more than "
        "this fraction since the last update",
    )

    @model_validator(mode="after")
    def _spring(self) -> "Plate":
        if self.surge == "spring" and self.surge_stiffness <= 0:
            raise ValueError("surge = 'spring' needs surge_stiffness > 0")
        if self.velocity[0] != 0.0 and self.surge == "restrained":
            raise ValueError("velocity: a horizontal velocity needs surge = 'free' or 'spring'")
        if self.fracture_strength is not None and (self.rigid or self.modes == 0):
            raise ValueError("fracture_strength: a rigid plate has no bending stress; give it modes")
        if not self.rigid and self.modes > 0 and self.youngs_modulus <= 0:
            raise ValueError("youngs_modulus must be > 0 for an elastic plate (or set rigid = true)")
        return self

    @property
    def n_modes(self) -> int:
        return 0 if self.rigid else self.modes


class Geometry(_Strict):
    fluid: list[FluidRegion] = Field(..., min_length=1, description="water regions")
    wall: list[Wall] = Field(default_factory=list, description="fixed walls")
    paddle: Paddle | None = Field(None, description="piston wave maker")
    plate: list[Plate] = Field(
        default_factory=list,
        description="floating elastic plates: one [geometry.plate] table, or several as "
        "[[geometry.plate]] (an array of tables)",
    )

    @field_validator("plate", mode="before")
    @classmethod
    def _one_plate_table(cls, v):
        return [v] if isinstance(v, dict) else v

    @property
    def plates(self) -> list[Plate]:
        return self.plate

    def plate_label(self, i: int) -> str:
        """The case-file name of plate i: geometry.plate, or geometry.plate[i] where there are several."""
        return "geometry.plate" if len(self.plate) == 1 else f"geometry.plate[{i}]"


class Time(_Strict):
    end_time: Real = Field(..., gt=0, description="simulated end time [s]")
    cfl: Real = Field(0.2, gt=0, le=1.0, description="advective limit dt <= cfl * h / u_max")
    viscous_number: Real = Field(0.125, gt=0, le=1.0, description="viscous limit dt <= c * h^2 / nu_max")
    force_number: Real = Field(0.25, gt=0, le=1.0, description="body-force limit dt <= c * sqrt(h / g)")
    max_dt: Real = Field(2.0e-3, gt=0, description="cap on the adaptive time step [s]")
    gravity_wave_number: Real | None = Field(
        None, gt=0, le=1.0,
        description="long-wave limit dt <= c * h / sqrt(g H), H the water's initial height; off "
        "by default. Needed only with solver.well_balanced = false at low viscosity (0.1 is "
        "safe there): docs/numerics.md, 'Well-balanced pressure'")
    fixed_dt: Real | None = Field(None, gt=0, description="use this fixed step instead (the paper used 1e-5 s)")
    min_dt: Real | None = Field(
        1.0e-7, gt=0,
        description="guard: stop the run (exit 5) when the adaptive step falls below this [s]; "
        "a collapsing step means the run is blowing up; not applied to fixed_dt",
    )


class Solver(_Strict):
    device: Literal["cpu", "cuda"] = Field(
        "cpu",
        description="where the particle passes and the pressure solve's CG run: 'cpu' (Numba "
        "threads) or 'cuda' (numba's CUDA target on an NVIDIA GPU; the neighbour list, the "
        "multigrid setup and the particle arrays stay on the host, docs/numerics.md, 'Kernels'); "
        "`overwash run --device` and `overwash resume --device` set it")
    pressure_solver: Literal["amg", "jacobi_cg", "jacobi"] = Field(
        "amg",
        description="'amg': assembled sparse PPE, CG preconditioned by pyamg; 'jacobi_cg': CG with "
        "a Jacobi preconditioner; 'jacobi': the paper's point iteration (Eq. 20)",
    )
    tolerance: Real = Field(
        1.0e-5, gt=0, lt=1,
        description="relative residual tolerance of the pressure solve, |b - A p| <= tolerance |b| "
        "(1e-5: tight enough that the small-amplitude wave heights agree with 1e-6's, where at "
        "1e-4 they depended on the order of the rows in the solve; docs/numerics.md, 'Pressure "
        "solvers')")
    max_iterations: Int = Field(2000, ge=1, description="iteration cap of the pressure solve")
    amg_rebuild_factor: Real = Field(
        1.5, ge=1.0, description="rebuild the AMG hierarchy once iterations exceed this times the fresh count"
    )
    neighbour_list_steps: Int = Field(
        1, ge=1, le=16,
        description="size each particle's neighbour-list skin for this many steps of its motion and "
        "keep the list while every particle stays inside its skin (1 = a new list every step; "
        "docs/performance.md)",
    )
    free_surface: Literal["divergence", "density"] = Field(
        "divergence", description="free-surface test: div r < threshold (Eq. 38) or kernel density < threshold rho (Eq. 37)"
    )
    free_surface_threshold: Real | None = Field(
        None, gt=0, description="default 1.5 for 'divergence', 0.9 for 'density'"
    )
    free_surface_scan: Bool = Field(
        False,
        description="also take a particle that the threshold leaves inside for free surface when "
        "the cone of its support along its outward normal holds no fluid or wall particle "
        "(Marrone et al. 2010's umbrella scan): thin, squeezed sheets on walls and plates, whose "
        "wall particles and crowding fill div r",
    )
    surface_pressure: Literal["zero", "offset"] = Field(
        "offset",
        description="Dirichlet value on free-surface particles: 'offset' rho g dx/2 along the "
        "outward normal (p = 0 at the water's edge, half a spacing outside them: exact "
        "hydrostatics and a floating plate's buoyancy), or 'zero' (the paper: the pressure field "
        "sits rho g dx/2 low); see docs/numerics.md",
    )
    pressure_gradient: Literal["corrected", "difference", "symmetric"] = Field(
        "corrected",
        description="pressure gradient: 'symmetric' (Eq. 24), 'difference' sum V (p_j - p_i) grad W, "
        "or 'corrected' (difference form with kernel-gradient correction)",
    )
    pressure_laplacian: Literal["compact", "corrected"] = Field(
        "compact",
        description="the PPE's Laplacian: 'compact' (Shao-Lo, Eq. 19) or 'corrected': each pair's "
        "coefficient scaled by the mean of e . L e over its two particles (L the kernel-gradient "
        "correction, e the pair's direction), so that the solve expects the corrected gradient "
        "that it is applied with where supports are cut (free surface, impacts); the same matrix "
        "where L = I, still symmetric: docs/numerics.md, 'Pressure Laplacian'",
    )
    pressure_position: Literal["end", "midpoint"] = Field(
        "midpoint",
        description="where the pressure solve sees the particles: 'midpoint' r^n + dt/2 u*, "
        "neutral for a gravity wave, or 'end' r^n + dt u* (the paper's Eq. 15), which damps one "
        "by about pi omega dt / 2 per period; the midpoint needs "
        "the surface projection passes, without which short surface waves grow: docs/numerics.md, "
        "'Time integration'",
    )
    surface_projection_passes: Int = Field(
        3, ge=0, le=10,
        description="passes that remove, within the step, the divergence the pressure solve leaves "
        "in the rows next to the free surface (its compact Laplacian is not the divergence of its "
        "corrected gradient there); left to the next step, it makes short surface waves grow under "
        "the midpoint solve. 0 = off (enough with the end solve): docs/numerics.md, 'Time "
        "integration'",
    )
    well_balanced: Bool = Field(
        True,
        description="solve the pressure equation for the departure from the hydrostatic field "
        "rho0 g (level - y) and apply that field's gradient exactly, so that water at rest is a "
        "discrete solution on any particle arrangement; false solves for p itself, as the paper "
        "(docs/numerics.md, 'Well-balanced pressure')",
    )
    clamp_negative_pressure: Bool = Field(
        False,
        description="set the fluid pressures that the solve leaves below zero (gauge) to zero "
        "before they are applied: where spray lands on a crest a near-surface row can take a "
        "large negative pressure whose gradient throws its particle out of the water (water at a "
        "free surface holds no tension); off by default (docs/numerics.md, 'Negative pressure')",
    )
    density_relaxation: Real = Field(
        0.02, ge=0, le=1,
        description="weight of the density-invariant PPE source gamma (1 - V sum W) / dt^2 "
        "(Asai et al. 2012), which stops the volume drift of the divergence-free source; 0 = off",
    )
    surface_viscosity: Bool = Field(True, description="extra free-surface viscosity of Eq. 39")
    shifting: Bool = Field(True, description="Lind et al. (2012) particle shifting with free-surface correction")
    shifting_law: Literal["velocity", "velocity_local", "lind"] = Field(
        "velocity",
        description="'velocity': D = c h |u| dt (Skillen et al. 2013); 'velocity_local': the "
        "same with the largest speed among the particle and its neighbours; 'lind': D = c h^2 "
        "(Lind et al. 2012)",
    )
    shifting_coefficient: Real | None = Field(
        None, ge=0, description="c in the shifting law; default 2 for the velocity laws, 0.5 for 'lind'"
    )
    free_surface_band: Real = Field(
        0.2, ge=0, le=0.5,
        description="width of the div r band above the threshold over which a row blends from "
        "p = 0 into the Poisson row (Skillen et al. 2013; 0.2 in ISPH_DualSPHysics); 0 = sharp",
    )
    shifting_velocity_correction: Bool = Field(
        False, description="carry the velocity with a shifted particle, u += dr . grad u "
        "(Lind et al. 2012's Taylor correction)",
    )

    @model_validator(mode="after")
    def _threshold(self) -> "Solver":
        if self.free_surface_threshold is None:
            self.free_surface_threshold = 1.5 if self.free_surface == "divergence" else 0.9
        if self.shifting_coefficient is None:
            self.shifting_coefficient = 0.5 if self.shifting_law == "lind" else 2.0
        return self


class Output(_Strict):
    gauges: list[Real] = Field(default_factory=list, description="x of the wave gauges [m]")
    pressure_probes: list[Point] = Field(default_factory=list, description="[x, y] of pressure probes [m]")
    probe_interval: Real = Field(0.01, gt=0, description="sampling interval of gauges and probes [s]")
    snapshot_interval: Real = Field(0.1, gt=0, description="interval of particle snapshots [s]")
    snapshots: Bool = Field(True, description="write ParaView particle snapshots")
    checkpoint_interval: Real | None = Field(
        None, gt=0,
        description="write a restart checkpoint (HDF5, checkpoints/) every this many simulated "
        "seconds, and at the end; none if omitted (SIGTERM/SIGINT still write one)",
    )
    checkpoints_kept: Int = Field(3, ge=1, description="number of newest checkpoints kept; older ones are deleted")
    check_interval: Int = Field(
        10, ge=1,
        description="run the guards (non-finite values, particles leaving the domain) every this "
        "many steps, and always before a snapshot or a checkpoint",
    )
    escape_fraction: Real = Field(
        0.01, ge=0, le=1,
        description="guard: stop the run (exit 4) once more than this fraction of the fluid "
        "particles has left the domain (those that leave are removed and counted)",
    )


class Case(_Strict):
    name: str = Field("case", min_length=1, description="short name of the case")
    description: str = Field("", description="free text")
    fluid: Fluid = Field(default_factory=Fluid)
    resolution: Resolution = Field(default_factory=Resolution)
    geometry: Geometry
    time: Time
    solver: Solver = Field(default_factory=Solver)
    output: Output = Field(default_factory=Output)

    @model_validator(mode="after")
    def _inside_domain(self) -> "Case":
        xmin, xmax, ymin, ymax = self.domain_bounds()
        for i, xg in enumerate(self.output.gauges):
            if not (xmin <= xg <= xmax):
                raise ValueError(f"output.gauges[{i}]: x = {xg} is outside the domain [{xmin}, {xmax}]")
        dx = self.resolution.dx
        spans = []
        for i, pl in enumerate(self.geometry.plates):
            name = self.geometry.plate_label(i)
            lo, hi = pl.x0 - 0.5 * pl.length, pl.x0 + 0.5 * pl.length
            if not (xmin <= lo and hi <= xmax):
                raise ValueError(f"{name}: the plate [{lo}, {hi}] is outside the domain [{xmin}, {xmax}]")
            if pl.thickness < dx * (1 - 1e-9):
                raise ValueError(f"{name}.thickness: {pl.thickness} m is thinner than dx = "
                                 f"{dx} m (the plate needs at least one particle row)")
            for j, (lo_j, hi_j) in enumerate(spans):
                # ends are put on the lattice (initial_centre): closer than dx they would touch
                if lo < hi_j + dx * (1 - 1e-9) and lo_j < hi + dx * (1 - 1e-9):
                    raise ValueError(f"{name}: the plate [{lo}, {hi}] overlaps plate [{j}] "
                                     f"[{lo_j}, {hi_j}] or is closer to it than dx")
            spans.append((lo, hi))
        if len({pl.coupling for pl in self.geometry.plates}) > 1:
            raise ValueError("geometry.plate: all plates need the same coupling (they are solved together)")
        for i, (xp, yp) in enumerate(self.output.pressure_probes):
            if not (xmin <= xp <= xmax and ymin <= yp <= ymax):
                raise ValueError(f"output.pressure_probes[{i}]: ({xp}, {yp}) is outside the domain")
        return self

    def domain_bounds(self) -> tuple[float, float, float, float]:
        pts = [p for r in self.geometry.fluid for p in r.polygon]
        pts += [p for w in self.geometry.wall for p in w.polyline]
        if self.geometry.paddle is not None:
            pd = self.geometry.paddle
            pts += [(pd.x, pd.bottom), (pd.x, pd.top)]
        xs = [p[0] for p in pts]
        ys = [p[1] for p in pts]
        return min(xs), max(xs), min(ys), max(ys)

    @property
    def discretisation(self):
        """The case's Discretisation (dx, h, kernel, particle volume and mass)."""
        from ..discretisation import Discretisation

        return Discretisation.from_case(self)

    @property
    def h(self) -> float:
        return self.discretisation.h
