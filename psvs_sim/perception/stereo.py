"""Pair geometry for perception, all through the optics package: the checks of a
configuration, triangulation and reprojection, the disparity range of a working depth
range, and the covariance of a pair's point (:func:`pair_covariance`, in the candidate-pair
kernel of :mod:`psvs_sim.perception.correspondence`).

The PSVS's two virtual cameras share the real camera's rotation, so the epipolar lines
are the image rows, up to case 1's small vertical disparity (eq. 16). Rather than
re-deriving a tolerance per case, a candidate pair is reconstructed with the paper's
equations for the configured case (eqs. 12-19) and its residual is the distance of its
pixels from the point's pinhole reprojections, in closed form
(``optics.reconstruction.pair_geometry``): the pair's distance from its
epipolar line, exact for both cases.
"""

from __future__ import annotations

import weakref

import numpy as np

from psvs_sim.errors import ConfigError
from psvs_sim.jit import njit
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.projection import project_pinhole
from psvs_sim.optics.reconstruction import reconstruct
from psvs_sim.perception.two_view import CalibratedPSVS


class _PerConfig:
    """Values perception derives from a frozen configuration, held here by the object's
    identity (hashing a configuration costs more than most of them) and forgotten with it:
    the configuration itself is never written."""

    def __init__(self):
        self._values: dict[tuple, tuple[weakref.ref, object]] = {}

    def get(self, config, key, compute):
        k = (id(config), key)
        hit = self._values.get(k)
        if hit is not None and hit[0]() is config:
            return hit[1]
        value = compute()
        try:
            ref = weakref.ref(config, lambda _, k=k: self._values.pop(k, None))
        except TypeError:  # an object without weak references (a duck-typed configuration): not remembered
            return value
        self._values[k] = (ref, value)
        return value


_per_config = _PerConfig()


def check_config(config) -> None:
    """Refuse a configuration perception cannot use (NaN intrinsics, zero baseline...), and
    a built PSVS (non-zero tolerances): perception needs a model of it, the drawing
    (``config.nominal()``, the paper's equations) or a calibration (:class:`CalibratedPSVS`).
    A frozen configuration that passed is remembered (:class:`_PerConfig`), so per-frame
    callers pay for the checks once."""
    if isinstance(config, (PSVSConfig, CalibratedPSVS)):
        _per_config.get(config, "checked", lambda: _check(config))
    else:
        _check(config)


def _check(config) -> bool:
    if isinstance(config, PSVSConfig) and not config.is_ideal:
        named = [n for n, v in config.tolerance_values().items() if v != config.nominal().tolerance_values()[n]]
        raise ConfigError(
            f"perception was given a built PSVS (non-zero {', '.join(named)}): give it a model, the drawing "
            "(config.nominal(), the paper's equations) or a calibration of the built PSVS")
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
    return True


def triangulate(config, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
    """(N, 3) points in the camera frame from (N, 2) left and right pixels: paper eqs.
    12-19, or a calibrated general model's rectified views with eqs. 17-19."""
    if isinstance(config, CalibratedPSVS):
        left = config.rectify(np.asarray(uv_left, float).reshape(-1, 2))[0]
        right = config.rectify(np.asarray(uv_right, float).reshape(-1, 2))[1]
        return config.to_camera(reconstruct(config.equivalent, left, right).reshape(-1, 3))
    return np.asarray(reconstruct(config, uv_left, uv_right), dtype=float).reshape(-1, 3)


def reproject(config, points: np.ndarray) -> np.ndarray:
    """(2, N, 2) model pixels of ``points`` in the left (0) and right (1) view."""
    if isinstance(config, CalibratedPSVS):
        return config.project(points)
    return np.asarray(project_pinhole(config, points).uv, dtype=float)


def disparity_range(config, z_min_m: float, z_max_m: float) -> tuple[float, float]:
    """(d_min, d_max) of on-axis points between the two depths, in pixels (remembered per
    configuration, :class:`_PerConfig`)."""
    return _per_config.get(config, ("disparity_range", z_min_m, z_max_m),
                           lambda: _disparity_range(config, z_min_m, z_max_m))


def _disparity_range(config, z_min_m: float, z_max_m: float) -> tuple[float, float]:
    uv = reproject(config, np.array([[0.0, 0.0, z_max_m], [0.0, 0.0, z_min_m]]))
    d = uv[0, :, 0] - uv[1, :, 0]
    return float(d[0]), float(d[1])


@njit
def pair_covariance(J, var_left, var_right, cov):
    """Write into ``cov`` (3, 3) the covariance J diag(var_l, var_l, var_r, var_r) J^T of a
    pair's point, J (3, 4) its reconstruction Jacobian: independent isotropic centroid
    noise of variance ``var_left`` / ``var_right`` (px^2) propagated to first order."""
    for a in range(3):
        for c in range(3):
            cov[a, c] = (J[a, 0] * var_left * J[c, 0] + J[a, 1] * var_left * J[c, 1]
                         + J[a, 2] * var_right * J[c, 2] + J[a, 3] * var_right * J[c, 3])
