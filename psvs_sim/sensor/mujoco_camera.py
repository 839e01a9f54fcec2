"""MuJoCo cameras from OpenCV intrinsics and poses.

MuJoCo cameras look along their own -Z with +Y up; OpenCV cameras along +Z with +Y
down (``psvs_sim.geometry.R_MJCAM_CVCAM``). MuJoCo's ``principal_pixel`` is the offset
of the image centre from the principal point; OpenCV puts pixel centres at integer
coordinates, so the centre of a W x H image is ((W - 1) / 2, (H - 1) / 2). Both facts
were measured on rendered images and are tested in ``tests/sensor/test_mujoco_camera.py``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from psvs_sim.errors import ModelError
from psvs_sim.geometry import R_MJCAM_CVCAM, matrix_to_quat_wxyz
from psvs_sim.validation import finite_array, pose_matrix

#: Nominal physical pixel pitch used only to give MuJoCo a sensor size; the projection
#: depends on focal and principal point in pixels alone.
_NOMINAL_PITCH_M = 1e-5

#: Geom groups hidden in the images of the calibration bench and the two-camera rig:
#: robot/housing visuals (2) and collision geoms (3).
HIDDEN_GROUPS = (2, 3)


def add_camera(body: mujoco.MjsBody, name: str, T_body_cam, K, width: int, height: int) -> mujoco.MjsCamera:
    """Add to ``body`` a MuJoCo camera whose image is the OpenCV pinhole projection ``K``.

    ``T_body_cam`` is the OpenCV camera frame (+Z forward, +Y down) in the body frame.
    """
    T = pose_matrix(T_body_cam, f"T_body_cam of camera {name!r}")
    K = finite_array(K, f"K of camera {name!r}", (3, 3))
    cam = body.add_camera()
    cam.name = name
    cam.pos = T[:3, 3]
    cam.quat = matrix_to_quat_wxyz(T[:3, :3] @ R_MJCAM_CVCAM.T)
    cam.resolution = [width, height]
    cam.sensor_size = [width * _NOMINAL_PITCH_M, height * _NOMINAL_PITCH_M]
    cam.focal_pixel = [K[0, 0], K[1, 1]]
    cam.principal_pixel = [(width - 1) / 2.0 - K[0, 2], (height - 1) / 2.0 - K[1, 2]]
    return cam


def make_lean(spec: mujoco.MjSpec, width: int, height: int) -> None:
    """Lean offscreen settings: no shadows and no multisampling (10x cheaper on a CPU rasteriser),
    and an offscreen buffer large enough for ``width`` x ``height``."""
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), width)
    spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), height)


def camera_pose_world(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    """World pose (OpenCV convention) of a named MuJoCo camera after ``mj_forward``."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cid < 0:
        raise ModelError(f"the model has no camera named {name!r}")
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[cid].reshape(3, 3) @ R_MJCAM_CVCAM
    T[:3, 3] = data.cam_xpos[cid]
    return T


def scene_option() -> mujoco.MjvOption:
    """Scene options that hide ``HIDDEN_GROUPS``."""
    opt = mujoco.MjvOption()
    for g in HIDDEN_GROUPS:
        opt.geomgroup[g] = 0
    return opt


def set_mocap_pose(model: mujoco.MjModel, data: mujoco.MjData, body: str, T_world_body: np.ndarray) -> None:
    """Place the mocap body ``body`` at the world pose ``T_world_body`` (call ``mj_forward`` after)."""
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if bid < 0 or model.body_mocapid[bid] < 0:
        raise ModelError(f"the model has no mocap body named {body!r}")
    mid = model.body_mocapid[bid]
    data.mocap_pos[mid] = T_world_body[:3, 3]
    data.mocap_quat[mid] = matrix_to_quat_wxyz(T_world_body[:3, :3])
