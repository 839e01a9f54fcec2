"""Ground-truth pixels of the TOB's LEDs: the exact projection (mirrors unfolded, the
splitter plate ray-traced with Snell's law), shared by ``render.json`` and the tests."""

from __future__ import annotations

import numpy as np

from psvs_sim.geometry import transform_points
from psvs_sim.optics.projection import project_exact
from psvs_sim.targets import LedTarget
from psvs_sim.validation import pose_matrix


def led_pixels(config, T_cam_tob, target: LedTarget = LedTarget()):
    """Exact projection of the three LEDs (order: 0 apex, 1 +y base, 2 -y base).

    Returns ``psvs_sim.optics.projection.Projection``: ``uv`` (2, 3, 2) and ``visible``
    (2, 3), view 0 = left, 1 = right.
    """
    T = pose_matrix(T_cam_tob, "T_cam_tob (pose of the LED target in the camera frame)")
    return project_exact(config, transform_points(T, target.led_positions()))


def drawn_leds(frame, config, T_cam_tob, target: LedTarget = LedTarget(), min_contrast: float = 0.12):
    """:func:`led_pixels` with ``visible`` narrowed to what the rendered views show.

    An LED counts as visible in a view when its exact pixel is on the sensor, its lit face
    (the TOB's -z side) is turned toward that view's virtual optical centre, and the view
    (``frame.left`` / ``frame.right``, before blending and noise) holds a spot at least
    ``min_contrast`` of full scale (the detector's default minimum contrast) above the view's
    median within the LED's image radius plus 1.5 px. The last test is what makes the ground
    truth follow the drawing: an LED too small or too far to be drawn, or hidden behind
    another object, is not visible however well its centre projects.
    """
    proj = led_pixels(config, T_cam_tob, target)
    T = pose_matrix(T_cam_tob, "T_cam_tob (pose of the LED target in the camera frame)")
    leds = transform_points(T, target.led_positions())
    lit_normal = -T[:3, 2]
    visible = proj.visible.copy()
    for v, (name, view) in enumerate((("left", frame.left), ("right", frame.right))):
        gray = view if view.ndim == 2 else view.max(axis=2)
        floor = float(np.median(gray)) + min_contrast * 255.0
        to_centre = config.centres_m[name] - leds
        dist = np.linalg.norm(to_centre, axis=1)
        for i in range(len(leds)):
            if not visible[v, i] or to_centre[i] @ lit_normal <= 0.0:
                visible[v, i] = False
                continue
            r = int(np.ceil(config.f_px * target.led_radius_m / dist[i] + 1.5))
            u, w = np.round(proj.uv[v, i]).astype(int)
            patch = gray[max(w - r, 0): w + r + 1, max(u - r, 0): u + r + 1]
            visible[v, i] = patch.size > 0 and float(patch.max()) >= floor
    return proj._replace(visible=visible)
