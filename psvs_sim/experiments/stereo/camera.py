"""The two-camera stereo rig as a MuJoCo sensor: two cameras on a body, synchronised or not.

Seed 002's point: on a moving robot the two shutters must fire together. :class:`StereoRigCamera`
renders the left camera, lets the caller advance the world by the shutter offset (physics
steps of an arm, or a moved mocap rig), then renders the right camera, so an unsynchronised
pair sees the scene from two different instants.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from psvs_sim.experiments.stereo.rig import StereoRigConfig
from psvs_sim.sensor.effects import apply_effects
from psvs_sim.sensor.mujoco_camera import add_camera, camera_pose_world, make_lean, scene_option
from psvs_sim.validation import positive


def add_stereo_rig(body: mujoco.MjsBody, config: StereoRigConfig, prefix: str = "rig") -> tuple[str, str]:
    """Add the rig's cameras ``{prefix}_left`` / ``{prefix}_right`` to ``body`` (its frame is the
    flange frame, e.g. ``psvs_mount``, or a mocap rig). Returns the two camera names."""
    names = (f"{prefix}_left", f"{prefix}_right")
    for name, T, K in ((names[0], config.T_rig_left, config.K_left), (names[1], config.T_rig_right, config.K_right)):
        add_camera(body, name, config.T_flange_rig @ T, K, config.width, config.height)
    return names


@dataclass
class StereoCapture:
    left: np.ndarray
    right: np.ndarray
    t_left_s: float
    t_right_s: float
    T_world_left: np.ndarray  # camera poses at their own exposure instants
    T_world_right: np.ndarray


class StereoRigCamera:
    """Renders the rig's two images from a compiled model holding :func:`add_stereo_rig`:
    RGB uint8 without ``effects``, else monochrome uint8 with the sensor effects applied
    (``rng``: seed or Generator for their noise)."""

    def __init__(self, model: mujoco.MjModel, config: StereoRigConfig, prefix: str = "rig", effects=None, rng=None):
        self.model = model
        self.config = config
        self.effects = effects
        self._rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.names = (f"{prefix}_left", f"{prefix}_right")
        for n in self.names:
            camera_pose_world(model, mujoco.MjData(model), n)  # ModelError if the camera is missing
        self._renderer = mujoco.Renderer(model, config.height, config.width)
        self._option = scene_option()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def render_one(self, data: mujoco.MjData, which: int) -> np.ndarray:
        self._renderer.update_scene(data, self.names[which], scene_option=self._option)
        image = self._renderer.render().copy()
        return image if self.effects is None else apply_effects(image, self.effects, self._rng)

    def capture(self, data: mujoco.MjData, shutter_offset_s: float = 0.0,
                advance: Callable[[float], None] | None = None) -> StereoCapture:
        """Expose the left camera now and the right one ``shutter_offset_s`` later.

        ``advance(dt)`` must move the world forward by ``dt`` seconds (and leave ``data``
        forward-computed); the default steps the physics (``mj_step``), which moves an arm
        under its controls but not a mocap body."""
        offset = positive(shutter_offset_s, "shutter_offset_s", strict=False)
        t0 = float(data.time)
        left = self.render_one(data, 0)
        T_left = camera_pose_world(self.model, data, self.names[0])
        if offset > 0:
            (advance or self._step_physics(data))(offset)
        right = self.render_one(data, 1)
        return StereoCapture(left, right, t0, t0 + offset, T_left, camera_pose_world(self.model, data, self.names[1]))

    def _step_physics(self, data: mujoco.MjData) -> Callable[[float], None]:
        def advance(dt: float) -> None:
            for _ in range(max(1, round(dt / self.model.opt.timestep))):
                mujoco.mj_step(self.model, data)
            mujoco.mj_forward(self.model, data)

        return advance


def mocap_rig_spec(config: StereoRigConfig, width: int | None = None, height: int | None = None,
                   body: str = "rig_mount") -> tuple[mujoco.MjSpec, mujoco.MjsBody]:
    """A robot-free bench: an empty lean world with the rig on the mocap body ``body`` (the
    stand-in for the flange). Add targets to the returned spec, then compile."""
    spec = mujoco.MjSpec()
    make_lean(spec, width or config.width, height or config.height)
    # The far clipping plane is zfar x the model's extent, which is small for a bench:
    # push it out so that targets a few metres away are drawn.
    spec.visual.map.zfar = 200.0
    mount = spec.worldbody.add_body()
    mount.name = body
    mount.mocap = True
    add_stereo_rig(mount, config)
    return spec, mount
