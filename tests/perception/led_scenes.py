"""Random TOB poses in the working volume and their exact LED pixels (test helper)."""

from __future__ import annotations

import numpy as np

from psvs_sim.geometry import make_pose, rpy_to_matrix, transform_points
from psvs_sim.optics import project_exact, project_pinhole
from psvs_sim.targets import LedTarget

#: the working volume of the must-show test: depth, tilt about x/y, any roll about the axis
Z_RANGE_M = (0.40, 0.90)
TILT_RAD = np.radians(25.0)
MIN_SEPARATION_PX = 8.0
EDGE_MARGIN_PX = 10.0


def led_pixels(config, T_cam_tob, target: LedTarget = LedTarget(), exact: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (2, 3, 2) [view, LED] and visibility (2, 3): exact (Snell-traced) or pinhole
    (what the MuJoCo renderer draws: pinhole cameras at the virtual centres)."""
    project = project_exact if exact else project_pinhole
    proj = project(config, transform_points(T_cam_tob, target.led_positions()))
    return proj.uv, proj.visible



def facing_views(config, t=(0.0, 0.0, 0.55)) -> tuple[np.ndarray, np.ndarray]:
    """Exact LED pixels (left (3, 2), right (3, 2)) of the TOB facing the camera, its origin at ``t`` (m)."""
    uv, _ = led_pixels(config, make_pose(t=list(t)))
    return uv[0], uv[1]


def random_pose(rng, config, target: LedTarget = LedTarget(), z_range=Z_RANGE_M, tilt=TILT_RAD, exact: bool = True):
    """A pose whose six LED images are all on the sensor and at least MIN_SEPARATION_PX apart."""
    w, h = config.width_px, config.height_px
    while True:
        z = rng.uniform(*z_range)
        # Lateral range: the left view of the centre at u > cx, right at u < cx; keep both in.
        x = rng.uniform(-0.03, 0.03) * z / 0.5
        y = rng.uniform(-0.08, 0.08) * z / 0.5
        R = rpy_to_matrix(rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt), rng.uniform(-np.pi, np.pi))
        T = make_pose(R, [x, y, z])
        uv, vis = led_pixels(config, T, target, exact)
        if not vis.all():
            continue
        p = uv.reshape(-1, 2)
        if np.any(p < EDGE_MARGIN_PX) or np.any(p[:, 0] > w - 1 - EDGE_MARGIN_PX) or np.any(p[:, 1] > h - 1 - EDGE_MARGIN_PX):
            continue
        dist = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(6) * 1e9
        if dist.min() < MIN_SEPARATION_PX:
            continue
        return T, uv
