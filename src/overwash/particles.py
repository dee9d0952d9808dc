"""Particle state as one flat structure of arrays.

Fluid particles come first (indices 0..n_fluid-1), boundary particles (fixed walls, paddle, plate)
after them, in that order. The pressure Poisson system is built over the fluid block only, so its size never
changes and a multigrid hierarchy can be reused across steps.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FLUID = 0
WALL = 1
PADDLE = 2
PLATE = 3
KIND_NAMES = {FLUID: "fluid", WALL: "wall", PADDLE: "paddle", PLATE: "plate"}


@dataclass
class Particles:
    pos: np.ndarray  # (N, 2) position [m]
    vel: np.ndarray  # (N, 2) velocity [m/s]; boundaries carry the wall velocity
    pressure: np.ndarray  # (N,) [Pa]
    kind: np.ndarray  # (N,) int8: FLUID, WALL, PADDLE
    n_fluid: int
    dx: float
    rho0: float
    # derived per step, kept for output and diagnostics
    surface: np.ndarray = field(default=None)  # (N,) int8, 1 on free-surface fluid particles
    div_r: np.ndarray = field(default=None)  # (N,) divergence of position
    wall_acc: np.ndarray = field(default=None)  # (N, 2) boundary acceleration (paddle)
    # fixed walls' surface, from the case geometry (static: rebuilt, not checkpointed): the
    # outward unit normal of the nearest wall surface and the depth behind it; depth < 0 on
    # particles without one (fluid, paddle, plate)
    wall_normal: np.ndarray = field(default=None)  # (N, 2)
    wall_depth: np.ndarray = field(default=None)  # (N,) [m]
    # the case's Discretisation (discretisation.py); dx and rho0 above are its values
    discretisation: object = field(default=None)

    def __post_init__(self):
        n = len(self.kind)
        if self.discretisation is None:
            raise ValueError("Particles needs the case's Discretisation (geometry.build_particles)")
        if (self.discretisation.dx, self.discretisation.rho0) != (self.dx, self.rho0):
            raise ValueError("Particles: dx and rho0 differ from the discretisation's")
        if self.surface is None:
            self.surface = np.zeros(n, dtype=np.int8)
        if self.div_r is None:
            self.div_r = np.full(n, 2.0)
        if self.wall_acc is None:
            self.wall_acc = np.zeros((n, 2))
        if self.wall_normal is None:
            self.wall_normal = np.zeros((n, 2))
        if self.wall_depth is None:
            self.wall_depth = np.full(n, -1.0)

    @property
    def n(self) -> int:
        return len(self.kind)

    @property
    def volume(self) -> float:
        return self.discretisation.volume

    @property
    def mass(self) -> float:
        return self.discretisation.mass

    @property
    def fluid(self) -> slice:
        return slice(0, self.n_fluid)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every per-particle array, by name (snapshots, checkpoints)."""
        return {
            "pos": self.pos,
            "vel": self.vel,
            "pressure": self.pressure,
            "kind": self.kind,
            "surface": self.surface,
            "div_r": self.div_r,
        }
