"""Pair geometry for perception: 3-D points of candidate left/right pixel pairs, their
epipolar (reprojection) residuals and covariances, all through the optics package.

The PSVS's two virtual cameras share the real camera's rotation, so the epipolar lines
are the image rows, up to case 1's small vertical disparity (eq. 16). Rather than
re-deriving a tolerance per case, a candidate pair is reconstructed with the paper's
equations for the configured case (``optics.reconstruct``, eqs. 12-19) and reprojected
into both views with the pinhole model (``optics.project_pinhole``): the residual is
the pair's distance from its epipolar line, exact for both cases.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import ConfigError
from psvs_sim.optics.projection import project_pinhole, project_pinhole_unchecked
from psvs_sim.optics.reconstruction import reconstruct, reconstruct_pairs

#: pixel step of the numeric Jacobian of the reconstruction
_STEP_PX = 1e-3
#: (9, 1, 4) offsets of (uL, vL, uR, vR): none, then +step and -step of each coordinate
_PERTURB = np.zeros((9, 1, 4))
for _k in range(4):
    _PERTURB[1 + 2 * _k, 0, _k], _PERTURB[2 + 2 * _k, 0, _k] = _STEP_PX, -_STEP_PX
del _k


def check_config(config) -> None:
    """Refuse a configuration perception cannot use (NaN intrinsics, zero baseline...)."""
    try:
        K = np.asarray(config.K, dtype=float)
        vals = {"f_px": float(config.f_px), "baseline_m": float(config.baseline_m)}
        size = (int(config.width_px), int(config.height_px))
    except (AttributeError, TypeError, ValueError) as exc:
        raise ConfigError(f"config must be a PSVSConfig (K, f_px, baseline_m, width_px, height_px): {exc}") from None
    if K.shape != (3, 3) or not np.isfinite(K).all():
        raise ConfigError("config.K must be a finite 3x3 intrinsic matrix")
    for name, v in vals.items():
        if not np.isfinite(v) or v <= 0:
            raise ConfigError(f"config.{name} must be positive and finite, got {v}")
    if min(size) < 8:
        raise ConfigError(f"config image size {size} is too small")


def triangulate(config, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
    """(N, 3) points in the camera frame from (N, 2) left and right pixels (paper eqs. 12-19)."""
    return np.asarray(reconstruct(config, uv_left, uv_right), dtype=float).reshape(-1, 3)


def reproject(config, points: np.ndarray) -> np.ndarray:
    """(2, N, 2) pinhole pixels of ``points`` in the left (0) and right (1) view."""
    return np.asarray(project_pinhole(config, points).uv, dtype=float)


def disparity_range(config, z_min_m: float, z_max_m: float) -> tuple[float, float]:
    """(d_min, d_max) of on-axis points between the two depths, in pixels (cached on the
    configuration object, which is frozen: hashing a configuration costs more than this)."""
    cache = config.__dict__.setdefault("_disparity_ranges", {})
    key = (z_min_m, z_max_m)
    if key not in cache:
        uv = reproject(config, np.array([[0.0, 0.0, z_max_m], [0.0, 0.0, z_min_m]]))
        d = uv[0, :, 0] - uv[1, :, 0]
        cache[key] = (float(d[0]), float(d[1]))
    return cache[key]


def pair_points(config, uv_left: np.ndarray, uv_right: np.ndarray, sigma_left, sigma_right):
    """3-D points, epipolar residuals (px) and (N, 3, 3) covariances of N candidate pairs.

    The covariance propagates independent isotropic centroid noise (``sigma_*`` per pair,
    pixels) through a central-difference Jacobian of the reconstruction, all N pairs and
    their 8 perturbations in a single vectorised call. The pixels must be finite with
    positive disparities (as :func:`psvs_sim.perception.correspondence.candidate_pairs`
    guarantees before calling this): they are not checked again here.
    """
    uvl = np.asarray(uv_left, dtype=float).reshape(-1, 2)
    uvr = np.asarray(uv_right, dtype=float).reshape(-1, 2)
    n = len(uvl)
    LR = (np.concatenate([uvl, uvr], axis=1) + _PERTURB).reshape(-1, 4)  # (9 n, 4)
    P = reconstruct_pairs(config, LR[:, :2], LR[:, 2:]).reshape(9, n, 3)
    points = P[0]
    J = (P[1::2] - P[2::2]) / (2 * _STEP_PX)  # (4, n, 3): d point / d (uL, vL, uR, vR)
    var = np.empty((4, n))  # variances of (uL, vL, uR, vR); the sigmas are scalars or (n,)
    var[:2] = np.asarray(sigma_left, dtype=float) ** 2
    var[2:] = np.asarray(sigma_right, dtype=float) ** 2
    cov = np.einsum("kni,kn,knj->nij", J, var, J)
    e = project_pinhole_unchecked(config, points).uv - np.stack([uvl, uvr])  # (2 views, n, 2)
    resid = np.sqrt((e * e).sum(axis=-1)).max(axis=0)
    return points, resid, cov
