"""The pinhole camera that renders the transmitted (right) view.

The tilted splitter plate is astigmatic: rays in the mirrors' plane (X-Z) and across it
(Y) are displaced differently, so no single centre with the real camera's intrinsics
reproduces the exact projection (``project_exact``). MuJoCo can only render pinholes;
the best one is fitted here by least squares to exact projections over the working
volume: its own centre and its own fx, fy, cx, cy. Measured at the defaults (3 mm BK7,
640 x 480, f = 1627.6 px, 400-1300 mm): the shared-K pinhole of ``config.centres_m``
is off by up to 0.36 px (rms 0.12 px); the fitted one by up to 0.22 px (rms 0.05 px),
mostly at the image corners at 400 mm. The reflected (left) view is exact as a pinhole.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import least_squares

from psvs_sim.optics.projection import project_exact

#: Depths (m) of the fit samples: the working volume of the paper's accuracy tests.
FIT_DEPTHS_M = (0.40, 0.55, 0.70, 0.85, 1.00, 1.15, 1.30)


def project(K: np.ndarray, centre: np.ndarray, points_cam: np.ndarray) -> np.ndarray:
    """(N, 2) pixels of camera-frame points through a pinhole at ``centre`` with the
    real camera's rotation and intrinsics ``K``."""
    d = np.asarray(points_cam, float) - centre
    return np.column_stack([K[0, 2] + K[0, 0] * d[:, 0] / d[:, 2], K[1, 2] + K[1, 1] * d[:, 1] / d[:, 2]])


@lru_cache(maxsize=32)
def right_view_pinhole(config) -> tuple[np.ndarray, np.ndarray]:
    """(K, centre): the least-squares pinhole of the exact right view (see the module
    docstring); exactly ``(config.K, config.centres_m["right"])`` for a plate of zero thickness."""
    K0, c0 = config.K, config.centres_m["right"]
    if config.plate_thickness_m == 0.0:
        return np.array(K0), np.array(c0)

    u, v, z = np.meshgrid(np.linspace(0, config.width_px - 1, 17), np.linspace(0, config.height_px - 1, 13), FIT_DEPTHS_M)
    u, v, z = u.ravel(), v.ravel(), z.ravel()
    pts = np.column_stack([(u - K0[0, 2]) / K0[0, 0] * (z - c0[2]) + c0[0], (v - K0[1, 2]) / K0[1, 1] * (z - c0[2]) + c0[1], z])
    exact = project_exact(config, pts)
    ok = exact.visible[1]
    pts, target = pts[ok], exact.uv[1][ok]

    def unpack(p):
        K = np.array([[p[3], 0.0, p[5]], [0.0, p[4], p[6]], [0.0, 0.0, 1.0]])
        return K, np.array(p[:3])

    p0 = [*c0, K0[0, 0], K0[1, 1], K0[0, 2], K0[1, 2]]
    fit = least_squares(lambda p: (project(*unpack(p), pts) - target).ravel(), p0, x_scale="jac")
    K, c = unpack(fit.x)
    K.setflags(write=False)
    c.setflags(write=False)
    return K, c
