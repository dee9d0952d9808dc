"""The discretisation of a case: particle spacing, smoothing length, kernel, particle volume
and mass, built once from the case and read by the particles, the step, the probes and the
bodies (one place for what was derived in several)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .kernels import KERNEL_IDS, SUPPORT


@dataclass(frozen=True)
class Discretisation:
    dx: float  # initial particle spacing [m]
    h_factor: float  # h / dx
    kernel: str  # the kernel's name (kernels.KERNEL_IDS)
    rho0: float  # rest density [kg/m^3]

    @classmethod
    def from_case(cls, case) -> "Discretisation":
        r = case.resolution
        return cls(float(r.dx), float(r.h_factor), str(r.kernel), float(case.fluid.density))

    @property
    def h(self) -> float:
        """Smoothing length [m]."""
        return self.h_factor * self.dx

    @property
    def kernel_id(self) -> int:
        """The kernel's number in the Numba kernels (kernels.KERNEL_IDS)."""
        return KERNEL_IDS[self.kernel]

    @property
    def support(self) -> float:
        """Radius of the kernel's support [m]."""
        return SUPPORT * self.h

    @property
    def volume(self) -> float:
        """Particle volume (area in 2D) [m^2]."""
        return self.dx * self.dx

    @property
    def mass(self) -> float:
        """Particle mass per unit width [kg/m]."""
        return self.rho0 * self.dx * self.dx

    def boundary_layers(self) -> int:
        """Rows of wall particles that fill the kernel's support behind a wall."""
        return int(math.ceil(2.0 * self.h / self.dx - 1e-9))
