"""Refractive index of optical glass from its Sellmeier equation.

n^2(lambda) = 1 + sum_i B_i lambda^2 / (lambda^2 - C_i), lambda in micrometres
(SCHOTT data sheet coefficients). N-BK7 gives n_d = 1.5168 at 587.6 nm; the thesis
(Table 3.2) quotes 1.515.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import ConfigError, InvalidInputError

#: SCHOTT Sellmeier coefficients (B1, B2, B3, C1, C2, C3), C in um^2.
SELLMEIER = {
    "N-BK7": (1.03961212, 0.231792344, 1.01046945, 0.00600069867, 0.0200179144, 103.560653),
    "N-SF11": (1.73759695, 0.313747346, 1.89878101, 0.013188707, 0.0623068142, 155.23629),
}
#: Validity range of the data sheets (m).
VALID_RANGE_M = (0.3e-6, 2.5e-6)


def sellmeier_index(glass: str, wavelength_m) -> np.ndarray:
    """Refractive index of ``glass`` at ``wavelength_m`` (scalar or array, metres)."""
    if glass not in SELLMEIER:
        raise ConfigError(f"unknown glass {glass!r}; known: {sorted(SELLMEIER)}")
    lam = np.asarray(wavelength_m, dtype=float)
    if not np.all(np.isfinite(lam)) or np.any(lam < VALID_RANGE_M[0]) or np.any(lam > VALID_RANGE_M[1]):
        raise InvalidInputError(f"wavelength_m must lie in {VALID_RANGE_M} m, got {wavelength_m!r}")
    b1, b2, b3, c1, c2, c3 = SELLMEIER[glass]
    l2 = (lam * 1e6) ** 2
    return np.sqrt(1.0 + b1 * l2 / (l2 - c1) + b2 * l2 / (l2 - c2) + b3 * l2 / (l2 - c3))


def index_of(material, wavelength_m) -> float:
    """Index of ``material``: a glass name (dispersive) or a fixed number (no dispersion)."""
    if isinstance(material, str):
        return float(sellmeier_index(material, wavelength_m))
    n = float(material)
    if not np.isfinite(n) or n <= 1.0:
        raise ConfigError(f"prism index must be a glass name or a number > 1, got {material!r}")
    return n
