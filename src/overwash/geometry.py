"""From case geometry to particles: water on a lattice, walls and paddle as particle layers.

- Water: lattice points ((i + 1/2) dx, (j + 1/2) dx) inside each fluid polygon that no wall
  takes and at least dx/2 from the paddle face, at rest with hydrostatic pressure below the
  region's highest point (its still-water level).
- Fixed walls: the lattice sites on the solid side of each polyline within `layers` dx of it
  (walls share the water's lattice; see wall_points).
- Paddle: a vertical plate of `layers` columns behind its face.
Default layers fill the kernel support: ceil(2h / dx).
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.path import Path as MplPath
from scipy.spatial import cKDTree

from .case.schema import Case
from .particles import FLUID, PADDLE, PLATE, WALL, Particles


def default_layers(case: Case) -> int:
    return case.discretisation.boundary_layers()


def _segment_distance_and_side(points: np.ndarray, a: np.ndarray, b: np.ndarray):
    ab = b - a
    L2 = float(ab @ ab)
    ap = points - a
    t = np.clip(ap @ ab / L2, 0.0, 1.0)
    closest = a + t[:, None] * ab
    dist = np.linalg.norm(points - closest, axis=1)
    cross = ab[0] * ap[:, 1] - ab[1] * ap[:, 0]  # > 0: left of a->b
    return dist, cross / math.sqrt(L2)


def polyline_distance_side(points: np.ndarray, polyline: np.ndarray):
    """Distance to a polyline and the signed side (> 0 left) of the nearest segment."""
    best = np.full(len(points), np.inf)
    side = np.zeros(len(points))
    for a, b in zip(polyline[:-1], polyline[1:]):
        d, s = _segment_distance_and_side(points, a, b)
        # at a shared vertex both segments are equally near: take the one that is clearer
        closer = (d < best - 1e-12) | ((np.abs(d - best) <= 1e-12) & (np.abs(s) > np.abs(side)))
        best = np.where(closer, d, best)
        side = np.where(closer, s, side)
    return best, side


def wall_points(polyline, solid_side: str, layers: int, dx: float) -> np.ndarray:
    """Lattice sites on the solid side of a polyline, up to `layers` dx from it.

    Walls share the water's lattice (as DualSPHysics's GenCase does), so that water next to a
    sloping wall is as evenly spaced as anywhere else: offset rows along a slope leave
    staircase gaps up to dx wide next to the water's lattice, into which particles fall at
    sqrt(2 g dx) and which start spurious motion at the shoreline. The price is a wall
    surface that is rough on the scale of dx.
    """
    poly = np.asarray(polyline, dtype=float)
    sign = -1.0 if solid_side == "right" else 1.0
    reach = layers * dx
    lo = poly.min(axis=0) - reach
    hi = poly.max(axis=0) + reach
    i0, i1 = math.floor(lo[0] / dx), math.ceil(hi[0] / dx)
    j0, j1 = math.floor(lo[1] / dx), math.ceil(hi[1] / dx)
    gx, gy = np.meshgrid((np.arange(i0, i1) + 0.5) * dx, (np.arange(j0, j1) + 0.5) * dx)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    dist, side = polyline_distance_side(pts, poly)
    solid = (side * sign > 0) | (dist < 1e-9 * dx)
    return pts[solid & (dist <= reach * (1 + 1e-9))]


def _merge_close(pts: np.ndarray, radius: float) -> np.ndarray:
    if len(pts) == 0:
        return pts
    tree = cKDTree(pts)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    drop = np.zeros(len(pts), dtype=bool)
    for i, j in pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]:
        if not drop[i] and not drop[j]:
            drop[j] = True
    return pts[~drop]


def paddle_points(case: Case, layers: int) -> np.ndarray:
    pd = case.geometry.paddle
    dx = case.resolution.dx
    ny = max(1, int(round((pd.top - pd.bottom) / dx)))
    # rows from the lower end itself up: the lowest row on the floor line, half a spacing above
    # the floor's top row, so that no water particle fits between the paddle and the floor
    # (with the lowest row at bottom + dx/2 the gap was a spacing, a 0.5 dx channel for a
    # particle kept 0.5 dx from both, with nothing behind the paddle)
    ys = pd.bottom + np.arange(ny + 1) * (pd.top - pd.bottom) / ny
    cols = [np.column_stack([np.full(len(ys), pd.x - (k + 0.5) * dx), ys]) for k in range(layers)]
    return np.concatenate(cols)


def fluid_points(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """Lattice points of all fluid regions, and the still-water level of each point."""
    dx = case.resolution.dx
    out, levels = [], []
    for region in case.geometry.fluid:
        poly = np.asarray(region.polygon, dtype=float)
        x0, y0 = poly.min(axis=0)
        x1, y1 = poly.max(axis=0)
        i0, i1 = math.floor(x0 / dx), math.ceil(x1 / dx)
        j0, j1 = math.floor(y0 / dx), math.ceil(y1 / dx)
        gx, gy = np.meshgrid((np.arange(i0, i1) + 0.5) * dx, (np.arange(j0, j1) + 0.5) * dx)
        pts = np.column_stack([gx.ravel(), gy.ravel()])
        inside = MplPath(poly).contains_points(pts)
        pts = pts[inside]
        out.append(pts)
        levels.append(np.full(len(pts), y1))
    pts = np.concatenate(out)
    lev = np.concatenate(levels)
    # overlapping regions: keep one particle per lattice site
    _, unique = np.unique(np.floor(pts / dx).astype(np.int64), axis=0, return_index=True)
    unique.sort()
    pts, lev = pts[unique], lev[unique]
    keep = np.ones(len(pts), dtype=bool)
    for wall in case.geometry.wall:
        # a lattice site that a wall takes is not water (walls share the lattice)
        d, side = polyline_distance_side(pts, np.asarray(wall.polyline, dtype=float))
        sign = -1.0 if wall.solid_side == "right" else 1.0
        keep &= ~(((side * sign > 0) | (d < 1e-9 * dx)) & (d <= (wall.layers or default_layers(case)) * dx))
    pd = case.geometry.paddle
    if pd is not None:
        in_span = (pts[:, 1] >= pd.bottom - 0.5 * dx) & (pts[:, 1] <= pd.top + 0.5 * dx)
        keep &= ~(in_span & (pts[:, 0] < pd.x + 0.5 * dx * (1 - 1e-6)))
    for plate in case.geometry.plates:
        keep &= ~_inside_plate(case, plate, pts)
    pts, lev = pts[keep], lev[keep]
    # Numbered along the water's longer extent first, across it second (a long basin column by
    # column): the pressure matrix's neighbours are then close in index, and the multigrid
    # smoother's row blocks (multigrid.sweep_blocks) are strips across the water, which few
    # pairs cross. Numbered row by row, a block of a long basin is shorter than one row of it
    # and many matrix entries reach into another block, where the sweep is Jacobi instead of
    # Gauss-Seidel (docs/numerics.md, "Pressure solvers").
    if len(pts):
        ij = np.floor(pts / dx).astype(np.int64)
        span = ij.max(axis=0) - ij.min(axis=0)
        slow, fast = (0, 1) if span[0] >= span[1] else (1, 0)
        order = np.lexsort((ij[:, fast], ij[:, slow]))
        pts, lev = pts[order], lev[order]
    return pts, lev


def still_level(case: Case) -> float:
    return max(p[1] for r in case.geometry.fluid for p in r.polygon)


def plate_points(case: Case) -> np.ndarray:
    """The plates' particles, plate after plate (each a contiguous block, in case order)."""
    from .bodies.plate import initial_centre, plate_reference_points

    out = [plate_reference_points(pl.length, pl.thickness, case.resolution.dx)
           + np.asarray(initial_centre(case, still_level(case), pl)) for pl in case.geometry.plates]
    return np.concatenate(out) if out else np.zeros((0, 2))


def _inside_plate(case: Case, plate, pts: np.ndarray) -> np.ndarray:
    """Lattice sites the plate takes: within dx/2 of its rectangle (the water keeps a half
    spacing from the plate's particles, as from a wall)."""
    from .bodies.plate import initial_centre

    dx = case.resolution.dx
    cx, cy = initial_centre(case, still_level(case), plate)
    tol = 0.5 * dx * (1 - 1e-6)
    return ((np.abs(pts[:, 0] - cx) < 0.5 * plate.length + tol)
            & (np.abs(pts[:, 1] - cy) < 0.5 * plate.thickness + tol))


def wall_surface(points: np.ndarray, case: Case) -> tuple[np.ndarray, np.ndarray]:
    """For each fixed-wall particle: the outward normal of the wall surface nearest to it (unit,
    towards the water) and its depth behind that surface, from the case's polylines.

    wall_contact uses them to keep water on the water's side of the surface itself: the wall
    particles share the water's lattice, and a particle can pass between lattice sites while
    staying 0.7 dx from every one of them, so a rule on distances to wall particles alone let
    run-up water creep through a sloping beach's layers (seen at nu = 1e-6: fluid particles
    inside the beach, falling through its hollow interior out of the domain).
    """
    n = len(points)
    depth = np.full(n, np.inf)
    normal = np.zeros((n, 2))
    for wall in case.geometry.wall:
        poly = np.asarray(wall.polyline, dtype=float)
        fluid_left = 1.0 if wall.solid_side == "right" else -1.0
        for a, b in zip(poly[:-1], poly[1:]):
            ab = b - a
            L = math.hypot(*ab)
            t = np.clip((points - a) @ ab / (L * L), 0.0, 1.0)
            closest = a + t[:, None] * ab
            off = closest - points
            d = np.linalg.norm(off, axis=1)
            seg_normal = fluid_left * np.array([-ab[1], ab[0]]) / L
            on_line = d < 1e-9 * case.resolution.dx
            nrm = np.where(on_line[:, None], seg_normal,
                           off / np.where(on_line, 1.0, d)[:, None])
            closer = d < depth - 1e-12
            depth = np.where(closer, d, depth)
            normal = np.where(closer[:, None], nrm, normal)
    return normal, depth


def build_particles(case: Case) -> Particles:
    dx = case.resolution.dx
    rho0 = case.fluid.density
    g = case.fluid.gravity
    fluid, level = fluid_points(case)
    walls = [wall_points(w.polyline, w.solid_side, w.layers or default_layers(case), dx)
             for w in case.geometry.wall]
    wall = _merge_close(np.concatenate(walls), 0.6 * dx) if walls else np.zeros((0, 2))
    paddle = (paddle_points(case, case.geometry.paddle.layers or default_layers(case))
              if case.geometry.paddle is not None else np.zeros((0, 2)))
    if len(paddle) and len(wall):
        # a wall particle under the paddle's sweep would sit inside the moving plate
        d = np.abs(wall[:, 0] - case.geometry.paddle.x)
        wall = wall[~((d < 0.5 * dx) & (wall[:, 1] > case.geometry.paddle.bottom))]
    plate = plate_points(case)
    pos = np.concatenate([fluid, wall, paddle, plate])
    kind = np.concatenate([np.full(len(fluid), FLUID), np.full(len(wall), WALL),
                           np.full(len(paddle), PADDLE), np.full(len(plate), PLATE)]).astype(np.int8)
    pressure = np.zeros(len(pos))
    pressure[: len(fluid)] = rho0 * g * np.maximum(level - fluid[:, 1], 0.0)
    wall_normal = np.zeros((len(pos), 2))
    wall_depth = np.full(len(pos), -1.0)  # < 0: no fixed surface (fluid, paddle, plate)
    if len(wall):
        sl = slice(len(fluid), len(fluid) + len(wall))
        wall_normal[sl], wall_depth[sl] = wall_surface(wall, case)
    return Particles(pos=np.ascontiguousarray(pos), vel=np.zeros_like(pos), pressure=pressure,
                     kind=kind, n_fluid=len(fluid), dx=dx, rho0=rho0, wall_normal=wall_normal,
                     wall_depth=wall_depth, discretisation=case.discretisation)
