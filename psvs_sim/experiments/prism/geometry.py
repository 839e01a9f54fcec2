"""Design geometry of the biprism (thesis Sec. 3.7, Fig. 3.6), for an aligned prism.

Back-projection in the plane y = 0 of a ray leaving the camera at angle theta from the
optical axis (toward +x, the right leg): refracted at the base, beta_1 = asin(sin(theta) / n);
incident on the leg at gamma = alpha - beta_1 (eq. 1: alpha = beta_1 + gamma); leaving at
gamma' = asin(n sin(gamma)); its direction is phi = alpha - gamma' from the axis (toward +x),
so the total deviation (eq. 2) is theta - phi = theta + gamma' - alpha.
Total internal reflection: gamma > beta_c = asin(1 / n), i.e. beta_1 < alpha - beta_c:
3.2 degrees for n = 1.5 and alpha = 45 degrees, the band the thesis quotes (inside the
glass); in air that is |theta| < asin(n sin(alpha - beta_c)) on each side of the apex.
The grazing ray (gamma' = 90 degrees) leaves along the leg, phi = alpha - 90 degrees.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.prism.trace import PrismConfig, RIGHT, LEFT, trace


def critical_angle(n: float) -> float:
    """beta_c = asin(1 / n), glass to air (rad)."""
    if not n > 1.0:
        raise InvalidInputError(f"index must be > 1, got {n!r}")
    return float(np.arcsin(1.0 / n))


def tir_band_internal(n: float, alpha: float) -> float:
    """Width (rad) of the internal angular field next to the apex lost to total internal
    reflection on one side: alpha - beta_c (thesis: 45 - 41.8 = 3.2 degrees for n = 1.5)."""
    return max(alpha - critical_angle(n), 0.0)


def tir_half_angle_air(n: float, alpha: float) -> float:
    """Camera ray angle (rad) from the axis below which rays on either side are lost (aligned prism)."""
    return float(np.arcsin(min(n * np.sin(tir_band_internal(n, alpha)), 1.0)))


def exit_angle(theta: np.ndarray, n: float, alpha: float) -> np.ndarray:
    """phi(theta) of the module docstring: direction (rad from the axis, + toward +x) of the ray
    leaving the right leg for a camera ray at theta > 0; NaN where totally reflected."""
    theta = np.asarray(theta, dtype=float)
    gamma = alpha - np.arcsin(np.sin(theta) / n)
    s = n * np.sin(gamma)
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(s) <= 1.0, alpha - np.arcsin(np.clip(s, -1, 1)), np.nan)


def parallel_exit_angle(n: float, alpha: float) -> float:
    """Camera ray angle whose ray leaves parallel to the axis (phi = 0): a lens with this
    half field of view has edge rays extending parallel (Fig. 3.6 'Region 2' boundary)."""
    return float(np.arcsin(n * np.sin(alpha - np.arcsin(np.sin(alpha) / n))))


def half_intervals(config: PrismConfig, z_m: float, half_fov_rad: float, wavelength_m: float = 587.6e-9,
                   samples: int = 4001) -> dict[int, tuple[float, float]]:
    """x interval (m, camera frame) of the plane y = 0 at depth ``z_m`` seen by each half
    (LEFT / RIGHT), from a fan of traced rays in the horizontal field +-half_fov_rad."""
    th = np.linspace(-half_fov_rad, half_fov_rad, samples)
    res = trace(config, np.column_stack([np.sin(th), np.zeros_like(th), np.cos(th)]), wavelength_m)
    out = {}
    for h in (LEFT, RIGHT):
        m = res.half == h
        if not np.any(m):
            out[h] = (np.nan, np.nan)
            continue
        o, d = res.origin[m], res.direction[m]
        x = o[:, 0] + (z_m - o[:, 2]) / d[:, 2] * d[:, 0]
        out[h] = (float(x.min()), float(x.max()))
    return out


def binocular_interval(config: PrismConfig, z_m: float, half_fov_rad: float, wavelength_m: float = 587.6e-9) -> tuple[float, float]:
    """x interval (m) of the plane y = 0 at depth ``z_m`` seen by BOTH halves (Fig. 3.6);
    (nan, nan) when there is none (beyond the zero-disparity point C of a narrow lens)."""
    iv = half_intervals(config, z_m, half_fov_rad, wavelength_m)
    lo = max(iv[LEFT][0], iv[RIGHT][0])
    hi = min(iv[LEFT][1], iv[RIGHT][1])
    return (lo, hi) if lo <= hi else (np.nan, np.nan)
