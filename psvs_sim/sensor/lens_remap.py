"""Lens distortion and sensor tilt in rendered views: a remap of each pinhole render.

MuJoCo renders pinholes. A view of a PSVS whose lens distorts (or whose sensor is tilted)
is rendered by a pinhole with the view's own intrinsics K_v (``psvs_rig.view_pinhole``)
but its focal lengths scaled by s <= 1 (the render covers every ray that reaches the
sensor: barrel distortion pulls rays from beyond the pinhole's corners), and then
resampled: the sensor pixel (u, v) shows the ray OpenCV's model sends there,
(u*, v*) = K undistort(K^-1 (u, v)) (``cv2.undistortPoints``, iterated to 1e-14), whose
pixel in the render is c_v + s ((u*, v*) - c_v), c_v the view's principal point (for the
right view's fitted plate pinhole, K_v ~ K on the camera rays, so the same holds).
Bilinear interpolation (``cv2.remap``) with the maps in OpenCV's fixed-point form.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)


@lru_cache(maxsize=8)
def ideal_pixels(config) -> np.ndarray:
    """(H, W, 2) float64: for every sensor pixel, the pinhole pixel K x of the ray the
    lens and the tilted sensor send to it."""
    W, H = config.width_px, config.height_px
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    grid = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    out = cv2.undistortPoints(grid, config.K, config.opencv_distortion, None, None, config.K, _CRITERIA).reshape(H, W, 2)
    out.setflags(write=False)
    return out


@lru_cache(maxsize=8)
def render_scale(config) -> float:
    """s: the factor on the render's focal lengths (1 without a lens model, and at most 1)
    that keeps every sensor pixel's ray within the render's outer pixel centres, where
    bilinear interpolation still has its four neighbours."""
    if not config.has_lens_model:
        return 1.0
    ideal = ideal_pixels(config)
    cx, cy = config.principal_point
    s = 1.0
    for c, size, comp in ((cx, config.width_px, 0), (cy, config.height_px, 1)):
        lo, hi = float(ideal[..., comp].min()), float(ideal[..., comp].max())
        s = min(s, c / max(c - lo, 1e-9), (size - 1 - c) / max(hi - c, 1e-9))
    return s


def scaled_intrinsics(K: np.ndarray, s: float) -> np.ndarray:
    """K with its focal lengths scaled by s about its principal point."""
    out = np.array(K, dtype=np.float64)
    out[0, 0] *= s
    out[1, 1] *= s
    return out


def remap_maps(config, K_view: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV fixed-point maps (``cv2.convertMaps``) that turn a render of the view with
    ``scaled_intrinsics(K_view, render_scale(config))`` into the sensor's image."""
    s = render_scale(config)
    ideal = ideal_pixels(config)
    cx, cy = float(K_view[0, 2]), float(K_view[1, 2])
    map_x = (cx + s * (ideal[..., 0] - cx)).astype(np.float32)
    map_y = (cy + s * (ideal[..., 1] - cy)).astype(np.float32)
    return cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)


def apply(image: np.ndarray, maps: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The sensor's image of a render (uint8, (H, W) or (H, W, 3))."""
    return cv2.remap(image, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
