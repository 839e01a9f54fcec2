"""A robot-free bench for point measurements with the rig: the rig on a mocap flange and a
small emissive disc facing it, found in both images by perception's blob detector.

A disc parallel to the image planes images as an exact circle, so its centroid is the
projection of its centre and a measurement's error is the detector's (or the rig's), not
a modelling bias. Used by the focal-length fit and the shutter-offset experiment.
"""

from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.stereo.camera import StereoCapture, StereoRigCamera, add_stereo_rig, mocap_rig_spec
from psvs_sim.experiments.stereo.rig import StereoRigConfig
from psvs_sim.geometry import make_pose
from psvs_sim.perception.detection import DetectorSettings, detect_blobs
from psvs_sim.robot import load_spec
from psvs_sim.sensor.mujoco_camera import make_lean, set_mocap_pose

#: Disc radius as a fraction of its distance (a 5 px radius image at f = 877 px).
DISC_RADIUS_PER_M = 0.006


class PointBench:
    """With ``robot`` (e.g. ``"puma761"``) the rig rides the arm's ``psvs_mount`` body and the
    arm moves by :meth:`set_joints`; without, a mocap flange moves by :meth:`set_flange`."""

    def __init__(self, rig: StereoRigConfig, max_distance_m: float = 2.5, robot: str | None = None):
        if robot is None:
            spec, _ = mocap_rig_spec(rig)
        else:
            spec = load_spec(robot)
            make_lean(spec, rig.width, rig.height)
            spec.visual.map.zfar = 200.0
            add_stereo_rig(spec.body("psvs_mount"), rig)
        spec.visual.quality.offsamples = 8  # grey-level edges, as a real sensor integrates
        mat = spec.add_material()
        mat.name = "disc"
        mat.rgba = [1, 1, 1, 1]
        mat.emission = 1.0
        disc = spec.worldbody.add_body()
        disc.name = "disc"
        disc.mocap = True
        g = disc.add_geom()
        g.name = "disc"
        g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        # Largest radius at compile time (bounding sphere); rescaled per distance in place.
        g.size = [DISC_RADIUS_PER_M * max_distance_m, 1e-4, 0]
        g.material = "disc"
        self.rig = rig
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._gid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "disc")
        self.camera = StereoRigCamera(self.model, rig)
        self.robot = robot
        if robot is None:
            self.set_flange(np.eye(4))
        else:
            self.set_joints(np.zeros(self.model.nq))

    def close(self) -> None:
        self.camera.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def set_flange(self, T_world_flange: np.ndarray) -> None:
        self.T_world_flange = np.array(T_world_flange, float)
        set_mocap_pose(self.model, self.data, "rig_mount", self.T_world_flange)
        mujoco.mj_forward(self.model, self.data)

    def set_joints(self, q) -> None:
        """Arm bench: joint positions ``q`` (rad), flange pose from MuJoCo's forward kinematics."""
        self.data.qpos[:] = q
        mujoco.mj_forward(self.model, self.data)
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "psvs_mount")
        self.T_world_flange = make_pose(self.data.xmat[bid].reshape(3, 3), self.data.xpos[bid])

    def place_disc(self, T_world_disc: np.ndarray, distance_m: float) -> None:
        """Put the disc at ``T_world_disc`` (its normal along the pose's z), sized for ``distance_m``."""
        self.model.geom_size[self._gid, 0] = DISC_RADIUS_PER_M * distance_m
        set_mocap_pose(self.model, self.data, "disc", T_world_disc)
        mujoco.mj_forward(self.model, self.data)

    def place_disc_in_left(self, p_left) -> None:
        """Put the disc at ``p_left`` (left camera frame of the current flange pose), facing the rig."""
        T_world_left = self.T_world_flange @ self.rig.T_flange_left
        self.place_disc(T_world_left @ make_pose(t=p_left), float(p_left[2]))

    def visible(self, p_left, margin_px: float = 3.0) -> bool:
        """Is the whole disc at ``p_left`` inside both images?"""
        uvL, uvR = self.rig.project(np.asarray(p_left, float)[None])
        m = DISC_RADIUS_PER_M * self.rig.K_left[0, 0] + margin_px
        return all(m <= uv[0] <= self.rig.width - 1 - m and m <= uv[1] <= self.rig.height - 1 - m for uv in (uvL[0], uvR[0]))

    def measure(self, shutter_offset_s: float = 0.0, advance: Callable[[float], None] | None = None) -> tuple[np.ndarray, np.ndarray, StereoCapture]:
        """Capture and return the disc's centroids (u, v) in the left and right images."""
        cap = self.camera.capture(self.data, shutter_offset_s, advance)
        settings = DetectorSettings(channel="mean", min_area_px=3)
        found = [detect_blobs(img, settings).blobs for img in (cap.left, cap.right)]
        if any(len(b) != 1 for b in found):
            raise InvalidInputError(f"the point target was not detected exactly once in both images (blobs found: {[len(b) for b in found]})")
        return found[0][0].centroid, found[1][0].centroid, cap
