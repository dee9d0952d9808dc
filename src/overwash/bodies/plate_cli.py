"""Text report of the plate's free-free modes, for the ``overwash modes`` command."""
from __future__ import annotations

from .plate_modes import PlateModes


def modes_report(n: int = 6, length: float = 1.0, E: float | None = None,
                 thickness: float | None = None, density: float | None = None) -> str:
    """Table of the first ``n`` free-free modes of a plate of length ``length`` = 2L [m].

    Columns: mode number (ERRATA numbering: odd antisymmetric, even symmetric), parity,
    lambda_n L, lambda_n [1/m]; with all of E [Pa], thickness [m] and density [kg/m^3] also the
    dry natural frequency omega_n = lambda_n^2 sqrt(E I/(rho A)) as f [Hz], and the period [s].
    Giving only some of E, thickness, density is an error.
    """
    given = [v is not None for v in (E, thickness, density)]
    if any(given) and not all(given):
        raise ValueError("dry frequencies need all of E, thickness and density")
    modes = PlateModes(length, n)
    lines = [
        f"Free-free Euler-Bernoulli modes, plate length 2L = {modes.length:g} m "
        f"(x in [-{modes.half_length:g}, {modes.half_length:g}] m)",
        "odd n: antisymmetric (sin/sinh), even n: symmetric (cos/cosh); "
        "normalised to int zeta_n^2 dx = 2L",
    ]
    freqs = None
    if all(given):
        freqs = modes.natural_frequencies(E, thickness, density)
        inertia, area = modes.section_properties(thickness)
        lines.append(f"E = {E:g} Pa, thickness = {thickness:g} m, density = {density:g} kg/m^3, "
                     f"I = {inertia:.6g} m^4 and A = {area:g} m^2 per metre width")
    header = f"{'n':>3}  {'parity':<13}  {'lambda_n L':>11}  {'lambda_n [1/m]':>14}"
    if freqs is not None:
        header += f"  {'f_n [Hz]':>12}  {'T_n [s]':>12}"
    lines += ["", header, "-" * len(header)]
    for i in range(modes.n_modes):
        row = (f"{modes.numbers[i]:>3d}  {modes.parity[i]:<13}  {modes.lambda_L[i]:>11.6f}  "
               f"{modes.lam[i]:>14.6f}")
        if freqs is not None:
            row += f"  {freqs.frequency[i]:>12.6g}  {freqs.period[i]:>12.6g}"
        lines.append(row)
    return "\n".join(lines) + "\n"
