"""Where the particle passes run: the backend value (Oceananigans' architecture argument).

A backend is a set of launchers with one signature per pass, the same for every backend; each
launcher runs the pass's body (the `*_over` functions of isph/ and bodies/: the work of each
particle of a range) over the particles: "cpu" with Numba threads (`prange` over chunks of
CPU_CHUNK particles), "cuda" with one CUDA thread a particle
(overwash.cuda_launchers, numba-cuda). The physics is written once, in the bodies; the step
asks its backend for the launchers and does not know which it has.

What the "cuda" backend runs on the GPU today: the particle passes and the pressure solve's
CG and V-cycle (isph/cuda_pcg.py). The neighbour list (a GPU build exists:
cuda_neighbours.py), the multigrid setup, the bodies' small systems and the output stay on
the host, and the particle arrays are host arrays that each launch copies to the device and
back: the backend computes the same step as the CPU one, not yet fast (docs/numerics.md,
"Kernels").
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

DEVICES = ("cpu", "cuda")
# Particles per call of a pass's body on the CPU (the launchers' prange runs over these
# chunks). A body is a loop over a range of particles rather than one particle because Numba
# does not inline a large body into the prange loop, and a call per particle with the bundles'
# arrays as arguments is slow (docs/numerics.md, "Kernels"); per chunk the call costs nothing
# measurable. (Numba's inline="always" with the bundles dropped the bodies' writes.)
CPU_CHUNK = 256
PASSES = ("effective_viscosity", "predict", "surface_pass", "row_counts", "fill_rows",
          "pressure_acceleration", "add_pressure_acceleration", "hydrostatic_acceleration",
          "correct", "wall_contact", "shift", "band_divergence", "mark_ring",
          "plate_pair_forces", "rhs_sensitivity")


def to_host(a):
    """A host array of `a` (a device array is copied; a host array is returned as it is)."""
    return a.copy_to_host() if hasattr(a, "copy_to_host") else a


def assign(obj, name: str, value) -> None:
    """obj.name = value in place where the shapes and dtypes agree (other objects may hold a
    reference to the same array; a device array stays on its device), else a new host array."""
    cur = getattr(obj, name, None)
    if (hasattr(cur, "copy_to_device") and cur.shape == value.shape
            and cur.dtype == value.dtype):
        cur.copy_to_device(np.ascontiguousarray(value))
    elif isinstance(cur, np.ndarray) and cur.shape == value.shape and cur.dtype == value.dtype:
        cur[...] = value
    else:
        setattr(obj, name, np.array(value))


class DeviceUnavailable(RuntimeError):
    """The case asks for a device that this machine does not have."""


def _cpu_launchers() -> SimpleNamespace:
    from .bodies import plate_coupling
    from .isph import corrector, free_surface, ppe, predictor, shifting, surface_projection

    return SimpleNamespace(
        effective_viscosity=predictor.effective_viscosity, predict=predictor.predict,
        surface_pass=free_surface.surface_pass, row_counts=ppe._row_counts,
        fill_rows=ppe._fill_rows, pressure_acceleration=corrector.pressure_acceleration,
        add_pressure_acceleration=corrector.add_pressure_acceleration,
        hydrostatic_acceleration=corrector.hydrostatic_acceleration, correct=corrector.correct,
        wall_contact=corrector.wall_contact, shift=shifting.shift,
        band_divergence=surface_projection._band_divergence,
        mark_ring=surface_projection._mark_ring,
        plate_pair_forces=plate_coupling.plate_pair_forces,
        rhs_sensitivity=plate_coupling.rhs_sensitivity)


def cuda_status() -> str | None:
    """None where CUDA kernels can run here (a GPU with its driver, or numba's simulator under
    NUMBA_ENABLE_CUDASIM=1), else why not, in one line."""
    try:
        from numba import cuda
    except Exception as exc:  # numba without its CUDA target
        return f"numba's CUDA target cannot be imported ({exc})"
    try:
        if cuda.is_available():
            return None
    except Exception as exc:
        return f"no usable CUDA device ({exc})"
    return "no CUDA GPU or driver found (numba.cuda.is_available() is False)"


def launchers(device: str) -> SimpleNamespace:
    """The launchers of `device` ("cpu" or "cuda"); DeviceUnavailable where it cannot run."""
    if device == "cpu":
        return _cpu_launchers()
    if device != "cuda":
        raise ValueError(f"device must be one of {DEVICES}, got {device!r}")
    why = cuda_status()
    if why is not None:
        raise DeviceUnavailable(f"solver.device = 'cuda': {why}; use 'cpu'")
    from . import cuda_launchers

    return SimpleNamespace(**{name: getattr(cuda_launchers, name) for name in PASSES})
