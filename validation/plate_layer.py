"""The water on and under the plate, snapshot by snapshot: is the water on top loading it as a
hydrostatic layer, and does the bottom face keep its pressure?

    python validation/plate_layer.py RUN_DIR

For each particle snapshot with t* >= 1, over the middle of the plate (10 cm in from each end):
the mean depth of water above the plate's top (column counts x dx), rho g times that depth, the
mean pressure of the fluid within 1.5 dx above the top and below the bottom (per column), how
many of the fluid particles below are flagged free surface (a Dirichlet p = 0 row there would
take the bottom face's pressure away), and the mean height of the free surface 5-30 cm off each
end of the plate, beside the plate's mean height.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from overwash.io.vtk import read_pvd, read_vtu
from overwash.particles import FLUID, PLATE


def _columns(x, x0, dx, n):
    return np.clip(((x - x0) / dx).astype(int), 0, n - 1)


def _surface_height(fluid, a, b, dx):
    f = fluid[(fluid[:, 0] >= a) & (fluid[:, 0] < b)]
    if not len(f):
        return np.nan
    cols = ((f[:, 0] - a) / dx).astype(int)
    top = np.full(cols.max() + 1, -np.inf)
    np.maximum.at(top, cols, f[:, 1])
    return float(top[np.isfinite(top)].mean())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    a = ap.parse_args(argv)
    with xr.open_dataset(a.run / "plate.nc") as ds:
        T, t0, dx = float(ds.attrs["period"]), float(ds.attrs["t0"]), float(ds.attrs["dx"])
    g_rho = 9.81 * 1000.0
    print("| t* | water above [cm] | rho g d [Pa] | p above [Pa] | p below [Pa] | surface-flagged below | "
          "surface in front [m] | behind [m] | plate mean y [m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for t, name in read_pvd(a.run / "snapshots" / "particles.pvd"):
        ts = (t - t0) / T
        if ts < 1.0:
            continue
        pos, data = read_vtu(a.run / "snapshots" / name)
        kind = data["kind"]
        plate, fluid = pos[kind == PLATE], pos[kind == FLUID]
        p, flagged = data["pressure"][kind == FLUID], data["free_surface"][kind == FLUID]
        x0, x1 = plate[:, 0].min(), plate[:, 0].max()
        n = int(np.ceil((x1 - x0) / dx)) + 1
        top = np.full(n, -np.inf)
        bottom = np.full(n, np.inf)
        np.maximum.at(top, _columns(plate[:, 0], x0, dx, n), plate[:, 1])
        np.minimum.at(bottom, _columns(plate[:, 0], x0, dx, n), plate[:, 1])
        mid = (fluid[:, 0] > x0 + 0.1) & (fluid[:, 0] < x1 - 0.1)
        c = _columns(fluid[:, 0], x0, dx, n)
        over = mid & (fluid[:, 1] > top[c])
        above = over & (fluid[:, 1] < top[c] + 1.5 * dx)
        below = mid & (fluid[:, 1] < bottom[c]) & (fluid[:, 1] > bottom[c] - 1.5 * dx)
        n_mid = max(1, int(round((x1 - x0 - 0.2) / dx)))
        depth = over.sum() * dx / n_mid
        print(f"| {ts:.2f} | {100 * depth:.1f} | {g_rho * depth:.0f} | {p[above].sum() / n_mid:.0f} | "
              f"{p[below].sum() / n_mid:.0f} | {int(flagged[below].sum())} of {int(below.sum())} | "
              f"{_surface_height(fluid, x0 - 0.3, x0 - 0.05, dx):.3f} | "
              f"{_surface_height(fluid, x1 + 0.05, x1 + 0.3, dx):.3f} | {plate[:, 1].mean():.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
