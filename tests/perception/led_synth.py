"""Synthetic complex images for perception tests: LED spots drawn as pixel-integrated
Gaussians (so their true centroid is known exactly), blended like the PSVS
(IC = k IL + (1 - k) IR), with background, Gaussian noise and 8-bit quantisation."""

from __future__ import annotations

import numpy as np
from scipy.special import erf


def spot_image(points_uv, width=640, height=480, sigma_px=1.6, amplitude=0.45, background=0.04,
               noise=0.0, rng=None, dtype=np.uint8, radius=6):
    """(H, W) image in [0, 1] scaled to dtype, one Gaussian spot per (u, v) row of ``points_uv``.

    ``amplitude`` is the peak brightness (fraction of full scale) of one spot; spots add.
    """
    img = np.full((height, width), background, dtype=np.float64)
    s2 = np.sqrt(2.0) * sigma_px
    for u, v in np.asarray(points_uv, dtype=float).reshape(-1, 2):
        iu, iv = int(round(u)), int(round(v))
        xs = np.arange(max(iu - radius, 0), min(iu + radius + 1, width))
        ys = np.arange(max(iv - radius, 0), min(iv + radius + 1, height))
        if xs.size == 0 or ys.size == 0:
            continue
        gx = 0.5 * (erf((xs + 0.5 - u) / s2) - erf((xs - 0.5 - u) / s2))
        gy = 0.5 * (erf((ys + 0.5 - v) / s2) - erf((ys - 0.5 - v) / s2))
        peak = (erf(0.5 / s2)) ** 2
        img[np.ix_(ys, xs)] += amplitude * np.outer(gy, gx) / peak
    if noise > 0:
        img += (rng or np.random.default_rng(0)).normal(0.0, noise, img.shape)
    img = np.clip(img, 0.0, 1.0)
    if dtype == np.uint8:
        return np.round(img * 255).astype(np.uint8)
    if dtype == np.uint16:
        return np.round(img * 65535).astype(np.uint16)
    return img.astype(dtype)


def pattern_image(config, T_cam_pattern, pattern, level=0.8, background=0.03, lighting=(0.0, 0.0), drop=(),
                  supersample=8):
    """(H, W) float complex image of the circles of ``pattern`` at ``T_cam_pattern`` (a
    plane facing the camera), each a flat disc drawn with its pixel coverage (``supersample``
    squared samples a pixel) at its pinhole centre and radius in each view, the views
    blended like the PSVS. ``lighting`` (gu, gv): the board's light changes by that fraction
    a pixel across the image (uneven lighting); ``drop``: circle indices left out (occluded).
    Returns the image and the circles' true centres in the camera frame."""
    from psvs_sim.geometry import transform_points
    from psvs_sim.optics import project_pinhole

    centres = transform_points(T_cam_pattern, pattern.centres())
    edge = centres + T_cam_pattern[:3, 0] * pattern.diameter_m / 2
    uv_c, uv_e = project_pinhole(config, centres).uv, project_pinhole(config, edge).uv
    w, h = config.width_px, config.height_px
    img = np.zeros((h, w))
    offs = (np.arange(supersample) + 0.5) / supersample - 0.5
    for view, weight in ((0, config.k), (1, 1.0 - config.k)):
        for i, ((u, v), e) in enumerate(zip(uv_c[view], uv_e[view])):
            if i in drop:
                continue
            r = float(np.linalg.norm(e - (u, v)))
            xs = np.arange(max(int(u - r) - 1, 0), min(int(u + r) + 3, w))
            ys = np.arange(max(int(v - r) - 1, 0), min(int(v + r) + 3, h))
            sx = (xs[:, None] + offs[None, :]).ravel()
            sy = (ys[:, None] + offs[None, :]).ravel()
            inside = (sx[None, :] - u) ** 2 + (sy[:, None] - v) ** 2 <= r * r
            cover = inside.reshape(len(ys), supersample, len(xs), supersample).mean(axis=(1, 3))
            img[np.ix_(ys, xs)] += weight * level * cover
    uu, vv = np.meshgrid(np.arange(w) - (w - 1) / 2, np.arange(h) - (h - 1) / 2)
    img *= 1.0 + lighting[0] * uu + lighting[1] * vv
    return np.clip(img + background, 0.0, 1.0), centres
