"""The plate's time series: motion, modal amplitudes, deflection, bending stress and the water
washing over it.

Written to plate.nc (xarray/NetCDF) and plate.csv next to the gauge time series, at the probe
interval. With a sinusoidal paddle the scaled time of the paper, t* = (t - t0)/T with
t0 = T (X0 - L)/lambda (the linear wave's arrival at the plate's front edge), is stored too.
"""
from __future__ import annotations

import numpy as np

from ..io.timeseries import write_timeseries

N_DEFLECTION = 41  # stations along the plate for the deflection profile


class PlateLog:
    def __init__(self, case, plate, still_level: float):
        from ..theory import wavelength

        self.case = case
        self.plate = plate
        self.dx = case.resolution.dx
        self.s = np.linspace(-0.5 * plate.length, 0.5 * plate.length, N_DEFLECTION)
        self.names = list(plate.state()) + ["max_stress", "max_stress_s", "max_strain",
                                            "overwash_volume", "overwash_max_depth", "wet_fraction"]
        self._n_state = len(plate.state())
        self.rows: list[np.ndarray] = []
        self.period = self.t0 = None
        pd = case.geometry.paddle
        if pd is not None and pd.motion == "sinusoidal":
            bottom = min(p[1] for r in case.geometry.fluid for p in r.polygon)
            lam = wavelength(pd.period, still_level - bottom, case.fluid.gravity)
            pl = plate.spec
            self.period = pd.period
            self.t0 = pd.period * (pl.x0 - 0.5 * pl.length - pd.x) / lam

    def sample(self, t: float, particles) -> None:
        st = self.plate.state()
        ow = self.plate.overwash(particles.pos[: particles.n_fluid], self.dx)
        sig, s_at = self.plate.largest_stress()
        strain = float(self.plate.bending_strain(np.array([s_at]))[0])
        row = ([t] + [st[k] for k in self.names[: self._n_state]] + [sig, s_at, strain]
               + [ow[k] for k in self.names[self._n_state + 3:]])
        self.rows.append(np.concatenate([row, self.plate.deflection(self.s),
                                         self.plate.bending_stress(self.s)]))

    def as_array(self) -> np.ndarray:
        width = 1 + len(self.names) + 2 * N_DEFLECTION
        return np.asarray(self.rows, dtype=float).reshape(-1, width)

    def restore(self, arr: np.ndarray) -> None:
        self.rows = [np.asarray(r, dtype=float) for r in np.asarray(arr)]

    def write(self, path_nc, path_csv) -> None:
        a = self.as_array()
        t = a[:, 0]
        k = len(self.names)
        variables = {name: a[:, 1 + i] for i, name in enumerate(self.names)}
        variables["deflection"] = (a[:, 1 + k:1 + k + N_DEFLECTION], "plate_s")
        variables["bending_stress"] = (a[:, 1 + k + N_DEFLECTION:], "plate_s")
        units = {"plate_x": "m", "plate_y": "m", "plate_u": "m/s", "plate_v": "m/s", "heave": "m", "surge": "m", "pitch_deg": "degree",
                 "force_y": "N/m", "overwash_volume": "m^2", "overwash_max_depth": "m",
                 "wet_fraction": "1", "deflection": "m", "max_stress": "Pa", "max_stress_s": "m",
                 "max_strain": "1", "bending_stress": "Pa"}
        attrs = {n: {"units": units.get(n, "m")} for n in variables}
        attrs["overwash_volume"]["long_name"] = "water on top of the plate per unit width"
        attrs["plate_u"]["long_name"] = "horizontal velocity of the centre of mass"
        attrs["plate_v"]["long_name"] = "vertical velocity of the centre of mass"
        attrs["heave"]["long_name"] = "vertical displacement of the centre of mass from its start"
        attrs["deflection"]["long_name"] = "elastic deflection along the plate (modal sum)"
        attrs["bending_stress"]["long_name"] = ("surface bending stress E H w'' along the plate "
                                                "(bottom face, tension positive)")
        attrs["max_stress"]["long_name"] = "bending stress of largest magnitude along the plate"
        attrs["max_stress_s"]["long_name"] = "where max_stress is, from the plate's centre"
        attrs["max_strain"]["long_name"] = "surface strain H w'' where max_stress is"
        if self.period is not None:
            variables["t_star"] = (t - self.t0) / self.period
            attrs["t_star"] = {"units": "1", "long_name": "(t - t0)/T, t0 = T (X0 - L)/lambda"}
            attrs.update(period=self.period, t0=self.t0)
        attrs.update(case=self.case.name, dx=self.dx)
        write_timeseries(path_nc, path_csv, t, variables,
                         station_coords={"plate_s": (("plate_s",), self.s)}, attrs=attrs)
