"""Accuracy of edge-pair 3-D points: error against a ground-truth outline, and the
first-order bound of pixel quantisation.

Quantisation bound. An edge pixel locates the edge to within one pixel: a uniform error of
standard deviation s_u = 1/sqrt(12) px in each of u_left, u_right (and v). The disparity
d = u_left - u_right then has s_d = sqrt(2) s_u, and to first order (Z' = f b' / d, with
Z' the depth from the virtual centres' plane and b' the effective baseline)

    s_Z = Z'^2 / (f b') * s_d                       (psvs_sim.optics.reconstruction.depth_error)
    s_X = sqrt((Z' s_u / f)^2 + (X' / Z' * s_Z)^2)   with X' = X - O1x (lateral from the left centre)
    s_Y = sqrt((Z' s_u / f)^2 + (Y / Z' * s_Z)^2)

(X = x_l Z' / f + O1x: a pixel error moves X by Z'/f, and the depth error moves it along
the viewing ray). The bound of one point is sqrt(s_X^2 + s_Y^2 + s_Z^2), its RMS 3-D error.

The measured error of a point is its distance to the ground-truth outline (the polygon's
segments in 3-D): an edge point may lie anywhere along the edge, so only the distance off
the outline is an error.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.reconstruction import depth_error
from psvs_sim.validation import finite_array

#: Standard deviation of a uniform error over one pixel.
SIGMA_PIXEL = 1.0 / np.sqrt(12.0)


def quantisation_sigma(config: PSVSConfig, points_cam) -> np.ndarray:
    """(N, 3) first-order standard deviations (s_X, s_Y, s_Z) in metres (module docstring)."""
    p = finite_array(points_cam, "points_cam", (None, 3))
    o1 = config.centres_m["left"]
    zp = p[:, 2] - o1[2]
    s_z = depth_error(config, p[:, 2], np.sqrt(2.0) * SIGMA_PIXEL)
    pix = zp * SIGMA_PIXEL / config.f_px
    s_x = np.hypot(pix, (p[:, 0] - o1[0]) / zp * s_z)
    s_y = np.hypot(pix, (p[:, 1] - o1[1]) / zp * s_z)
    return np.stack([s_x, s_y, s_z], axis=1)


def quantisation_bound(config: PSVSConfig, points_cam) -> np.ndarray:
    """(N,) first-order RMS 3-D error of pixel quantisation per point (metres)."""
    return np.linalg.norm(quantisation_sigma(config, points_cam), axis=1)


def outline_distance(points, outlines) -> tuple[np.ndarray, np.ndarray]:
    """Distance (N,) of each 3-D point to the nearest segment of closed polygons
    ``outlines`` (list of (K, 3)), and the index (N,) of the nearest polygon."""
    p = finite_array(points, "points", (None, 3))
    best = np.full(len(p), np.inf)
    which = np.full(len(p), -1, dtype=np.int64)
    for k, poly in enumerate(outlines):
        a = finite_array(poly, f"outline {k}", (None, 3))
        b = np.roll(a, -1, axis=0)
        ab = b - a
        t = np.einsum("nkj,kj->nk", p[:, None, :] - a[None], ab) / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-300)
        q = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
        d = np.linalg.norm(p[:, None, :] - q, axis=2).min(axis=1)
        closer = d < best
        best[closer] = d[closer]
        which[closer] = k
    return best, which
