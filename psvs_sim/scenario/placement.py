"""Where things stand in a scenario: the aimed hand-eye transform (pure geometry)."""

from __future__ import annotations

import numpy as np

from psvs_sim.geometry import invert_pose, make_pose, skew


def aimed_hand_eye(T_flange_cam, T_world_flange_aim, T_world_flange_goal, T_cam_tob_desired,
                   max_iterations: int = 1000) -> np.ndarray:
    """The camera mount that keeps ``T_flange_cam``'s camera position on the flange and tilts the
    camera (the smallest rotation of its Z axis) so that the TOB is at the image centre with the
    flange at ``T_world_flange_aim``.

    The TOB stands where the camera sees it at ``T_cam_tob_desired`` with the flange at the
    goal, so its place depends on the mount being solved for: a fixed point, reached in a few
    iterations. Paradigm 1 (paper Section VI-E) needs it: with the optical axis along the
    flange axis the TOB would lie 13 degrees off axis at the paper's initial state, outside the
    16 mm lens's +-11 x +-8 degree field of view, whereas the paper's Fig. 14 shows it in both views.
    """
    D = invert_pose(np.asarray(T_world_flange_aim, dtype=float)) @ np.asarray(T_world_flange_goal, dtype=float)
    t_fc = np.asarray(T_flange_cam, dtype=float)[:3, 3]
    ez = np.array([0.0, 0.0, 1.0])
    R = np.eye(3)
    for _ in range(max_iterations):
        p = (D @ make_pose(R, t_fc) @ T_cam_tob_desired)[:3, 3]  # TOB origin in the aim flange frame
        d = (p - t_fc) / np.linalg.norm(p - t_fc)
        v, c = np.cross(ez, d), float(ez @ d)
        R_next = np.eye(3) + skew(v) + skew(v) @ skew(v) / (1.0 + c)
        done = np.max(np.abs(R_next - R)) < 1e-14
        R = R_next
        if done:
            break
    return make_pose(R, t_fc)
