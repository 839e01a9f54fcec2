"""A scenario's disturbances of the world as loop hooks (:class:`psvs_sim.sim.loop.ServoLoop`).

* :class:`MovingTarget`: the TOB follows a motion ``pose(t)`` from its placement. It is put
  there before every exposure (the camera sees it where it is at that instant: exact for a
  mocap body, which no physics touches) and at the end of every cycle (for the reward, logs
  and renders).
* :class:`Occlusions`: LEDs hidden from views during time windows (the sensor's ``hide``).

Frame dropout and latency jitter belong to the camera stream and live in the loop itself.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from psvs_sim.geometry import invert_pose, make_pose, rotation_from_theta_u
from psvs_sim.pathfile import load_path
from psvs_sim.scenario.model import Occlusion, TargetMotion

_VIEW_ROWS = {"left": (0,), "right": (1,), "both": (0, 1)}


class ConstantVelocity:
    """``T(t)``: the placement translated at ``v`` (m/s, base axes) and rotated at ``w``
    (rad/s, base axes, about the TOB origin)."""

    def __init__(self, T0, v, w):
        self.T0, self.v, self.w = np.asarray(T0, dtype=float), np.asarray(v, dtype=float), np.asarray(w, dtype=float)

    def reset(self, seed: int) -> None:
        pass

    def pose(self, t: float) -> np.ndarray:
        return make_pose(rotation_from_theta_u(self.w * t) @ self.T0[:3, :3], self.T0[:3, 3] + self.v * t)


class RandomWalk:
    """The placement translated by a seeded Brownian motion of ``sigma`` m per sqrt(s) per axis,
    integrated over the instants it is asked for (which a loop visits in increasing order)."""

    def __init__(self, T0, sigma_m_per_sqrt_s: float):
        self.T0, self.sigma = np.asarray(T0, dtype=float), float(sigma_m_per_sqrt_s)
        self.reset(0)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng([seed, 2])
        self._t, self._offset = 0.0, np.zeros(3)

    def pose(self, t: float) -> np.ndarray:
        if t > self._t:
            self._offset = self._offset + self._rng.normal(0.0, self.sigma * np.sqrt(t - self._t), 3)
            self._t = t
        return make_pose(self.T0[:3, :3], self.T0[:3, 3] + self._offset)


class PathMotion:
    """A taught path's TOB poses played at ``speed``, moved so that its first pose is the
    placement (positions linear and orientations slerped between samples; held at the end)."""

    def __init__(self, T0, taught, speed: float):
        poses = taught.poses()
        shift = np.asarray(T0, dtype=float) @ invert_pose(poses[0])
        poses = shift @ poses
        self.t = (taught.t_s - taught.t_s[0]) / speed
        self.p = poses[:, :3, 3]
        self._slerp = Slerp(self.t, Rotation.from_matrix(poses[:, :3, :3]))

    def reset(self, seed: int) -> None:
        pass

    def pose(self, t: float) -> np.ndarray:
        t = min(max(t, 0.0), float(self.t[-1]))
        p = np.array([np.interp(t, self.t, self.p[:, i]) for i in range(3)])
        return make_pose(self._slerp([t]).as_matrix()[0], p)


def motion_of(spec: TargetMotion, T_world_tob: np.ndarray):
    """The motion object of a scenario's ``target_motion`` (None: the TOB stands still;
    ``operator`` motions are built by the teach layer, which knows the scene's piece)."""
    if spec.kind == "none":
        return None
    if spec.kind == "constant_velocity":
        return ConstantVelocity(T_world_tob, np.array(spec.velocity_mm_s) / 1e3, np.radians(spec.angular_velocity_deg_s))
    if spec.kind == "random_walk":
        return RandomWalk(T_world_tob, spec.sigma_mm_per_sqrt_s / 1e3)
    if spec.kind == "path":
        return PathMotion(T_world_tob, load_path(spec.file), spec.speed)
    return None


class MovingTarget:
    """Loop hook: the TOB at ``motion.pose(t)`` at every exposure and at the end of every cycle."""

    def __init__(self, motion):
        self.motion = motion

    def reset(self, loop, seed: int) -> None:
        self.motion.reset(seed)
        loop.world.set_tob_pose(self.motion.pose(0.0))

    def before_exposure(self, loop) -> None:
        loop.world.set_tob_pose(self.motion.pose(loop.time))

    def after_cycle(self, loop) -> None:
        loop.world.set_tob_pose(self.motion.pose(loop.time))
        mujoco.mj_kinematics(loop.world.model, loop.world.data)


class Occlusions:
    """Loop hook: before each exposure, hide the LEDs whose windows hold the exposure instant."""

    def __init__(self, windows: tuple[Occlusion, ...]):
        self.windows = tuple(windows)

    def mask(self, t: float) -> np.ndarray:
        """(2, 3) bool: ``[view, led]`` hidden at ``t``."""
        m = np.zeros((2, 3), dtype=bool)
        for w in self.windows:
            if w.start_s <= t < w.end_s:
                m[list(_VIEW_ROWS[w.view]), w.led] = True
        return m

    def reset(self, loop, seed: int) -> None:
        loop.sensor.hide(self.mask(0.0))

    def before_exposure(self, loop) -> None:
        loop.sensor.hide(self.mask(loop.time))
