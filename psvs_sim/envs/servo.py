"""``psvs_sim/Servo-v1``: visual servoing of the arm toward the LED target.

## Description

The PSVS on the arm's flange sees the TOB (three red LEDs); the task is the paper's
paradigm 1 (Section VI-E): bring the camera to the pose where the TOB is at the scenario's
goal ``T_cam_tob_desired`` (by default parallel to the camera frame, 550 mm along its Z
axis). The world comes from a scenario (default ``"paradigm1_random"``: the PUMA 761, the
paper's PSVS, paradigm 1's goal, a random start; see :mod:`psvs_sim.scenario`): robot, PSVS,
hand-eye transform, target, timing, sensor, disturbances (frame dropout, latency and its
jitter, occlusions, target motion) and the calibration the controller believes. One step is
one control cycle of the multi-rate simulation (:mod:`psvs_sim.sim.loop`; paradigm 1: 28 ms,
14 physics steps of 2 ms, frames at 60 Hz after their latency), the action applied through
damped least squares and the Ruckig limits (velocity, acceleration, jerk, position) whatever
the action mode.

## Action space

``Box(-1, 1, (6,), float32)``; values outside [-1, 1] are clipped.

| action_mode | meaning of a[i] | scaling |
| --- | --- | --- |
| ``"twist"`` (default) | camera twist (vx, vy, vz, wx, wy, wz), camera frame | ``max_linear_speed`` m/s (0.05), ``max_angular_speed`` rad/s (0.05) |
| ``"joint"`` | joint velocities q1..q6 | each joint's velocity limit |

A wrong shape or a complex or non-numeric action raises ``InvalidInputError``. A non-finite
action (NaN, inf) never reaches the actuators: the step brakes the arm (zero velocity
target, within the limits) and ``info["action_nonfinite"]`` is True.

## Observation space

``"pose"`` (default), ``Box((20,), float64)``:

| index | observation | unit | bounds |
| --- | --- | --- | --- |
| 0-2 | estimated PBVS translation error ``c*t_c`` (camera frame) | m | unbounded |
| 3-5 | estimated PBVS rotation error ``theta u(c*R_c)`` | rad | [-pi, pi] |
| 6 | tracked: 1 if the newest frame gave a pose (else 0, and 0-5 hold the last pose seen) | - | [0, 1] |
| 7 | age of the newest frame's exposure | s | [0, inf) |
| 8-13 | joint angles q1..q6 | rad | the joint limits |
| 14-19 | joint velocities | rad/s | the velocity limits |

``"features"``, ``Box((18,), float64)``: 0-11 the six LED centroids ``(u, v)`` of the newest
frame, left view LEDs 0-2 then the right view's (px, within the sensor, 0 where unknown);
12-17 their validity (0 or 1).

``"image"``, ``Box(0, 255, (H, W, 1), uint8)``: the newest complex image (the rendered
sensor), ``H x W`` the sensor's size, or the scenario's ``sensor.observation_image_size_px``
(area-averaged: small images for training).

``"state"`` (privileged truth), ``Box((32,), float64)``: 0-5 the true PBVS error (m, rad),
6-11 q (rad, the joint limits), 12-17 qd (rad/s, the velocity limits), 18-20 the TOB position in the base frame
(m), 21-24 its quaternion (w, x, y, z; [-1, 1]), 25-27 the flange position (m), 28-31 its
quaternion.

## Rewards

From the TRUE camera-to-TOB error (the simulated poses), each term in ``info``:

| term | value |
| --- | --- |
| ``reward_position`` | ``-position_weight |t_err| / 0.1 m`` |
| ``reward_orientation`` | ``-orientation_weight |theta_err| / 0.5 rad`` |
| ``reward_effort`` | ``-effort_weight |a|^2`` |
| ``reward_success`` | ``+success_bonus`` on the step that reaches success |
| ``reward_lost`` | on the step that ends the episode by losing the target: the position and orientation terms at the episode's start error, once per step left to ``horizon_steps`` |

so that losing the target never pays: it costs at least what the remaining steps would
have cost at the start error.

## Starting state

The scenario's ``start``: a random start (the camera displaced from its goal pose,
resampled until the IK succeeds within the joint limits, the arm manipulable and the three
LEDs inside both views), a flange state or joint angles. ``options={"initial_state": (x, y,
z mm, thx, thy, thz deg)}`` starts from that flange state (``"paper"`` for the paper's
initial state); ``options={"q0": q}`` from joint angles. The arm starts at rest.

## Episode end

Terminated on success: the true position error below ``success_tol_mm`` (1.0) and the
orientation error below ``success_tol_deg`` (0.5) for ``success_hold_s`` (0.28 s), or when
the target has not been tracked for ``lost_timeout_s`` (1.0 s). Truncated by ``TimeLimit``
(``max_episode_steps`` = 500 steps as registered).

## Info

``true_position_error_mm``, ``true_orientation_error_deg``, ``estimated_position_error_mm``,
``estimated_orientation_error_deg`` (NaN when not tracked), ``is_success``, ``tracking``
(perception status of the newest frame: found / partial / ambiguous / lost), ``tracked``,
``lost`` (the episode ended by losing the target), ``sim_time_s``, ``action_nonfinite``,
``frames_dropped`` and the reward terms.

## Arguments

``scenario`` (default ``"paradigm1_random"``) and keyword overrides of its fields,
``obs_mode``, ``action_mode``, ``sensor`` (``"fast"``/``"image"``; default the scenario's, and
``"image"`` for image observations; or a dict: an override of the scenario's ``sensor`` record,
like ``sensor={"observation_image_size_px": [160, 120]}``), ``render_mode`` (``"rgb_array"``), ``render_camera``
(``"overview"``: an external view of the arm, default; ``"psvs"``: the complex image), the
tolerances, scales and reward weights above, ``horizon_steps`` (default the registered
``max_episode_steps``, else 500).

## Version History

* v1: scenarios (``scenario=`` and field overrides); reward terms in ``info`` and a penalty for
  losing the target (v0 paid for losing it: ending an episode early cost less than servoing);
  the ``"state"`` observation at ``reset`` is the new episode's truth (v0 returned the
  previous episode's); bounded observation spaces; image observations ``(H, W, 1)`` with an
  optional size; the default render camera is ``"overview"``; ``render_fps`` = 1 / step.
* v0: initial release.
"""

from __future__ import annotations

import math

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from psvs_sim.control.pbvs import error_of_pose, pbvs_error
from psvs_sim.envs.base import BaseEnv, OverviewRenderer, check_options, norm3, scenario_of
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import invert_pose, matrix_to_quat_wxyz, state_to_pose
from psvs_sim.robot import solve_ik
from psvs_sim.sim.actions import apply_action
from psvs_sim.sim.servo import PAPER_INITIAL_STATE, USABLE
from psvs_sim.sim.session import build_session
from psvs_sim.sim.sensing import TobPoseCache
from psvs_sim.validation import finite_vector, positive

OBS_MODES = ("pose", "features", "image", "state")
ACTION_MODES = ("twist", "joint")
RENDER_CAMERAS = ("overview", "psvs")
#: Scales of the position and orientation reward terms (m, rad).
POSITION_SCALE_M, ORIENTATION_SCALE_RAD = 0.1, 0.5
DEFAULT_SCENARIO = "paradigm1_random"


class ServoEnv(BaseEnv):
    _name = "Servo-v1"

    def __init__(self, scenario=None, *, obs_mode: str = "pose", action_mode: str = "twist", sensor: str | dict | None = None,
                 render_mode: str | None = None, render_camera: str = "overview",
                 max_linear_speed: float = 0.05, max_angular_speed: float = 0.05,
                 success_tol_mm: float = 1.0, success_tol_deg: float = 0.5, success_hold_s: float = 0.28,
                 lost_timeout_s: float = 1.0, success_bonus: float = 10.0, position_weight: float = 1.0,
                 orientation_weight: float = 1.0, effort_weight: float = 0.01, horizon_steps: int | None = None,
                 motion=None, **scenario_fields):
        for name, value, allowed in (("obs_mode", obs_mode, OBS_MODES), ("action_mode", action_mode, ACTION_MODES),
                                     ("render_camera", render_camera, RENDER_CAMERAS)):
            if value not in allowed:
                raise InvalidInputError(f"{name} must be one of {list(allowed)}, got {value!r}")
        if render_mode not in (None, "rgb_array"):
            raise InvalidInputError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if isinstance(sensor, dict):  # the scenario's sensor record (the name is both an argument and a field)
            scenario_fields["sensor"], sensor = sensor, sensor.get("mode")
        scn = scenario_of(scenario, scenario_fields, self._default_scenario())
        sensor = ("image" if obs_mode == "image" else scn.sensor.mode) if sensor is None else sensor
        if sensor not in ("fast", "image"):
            raise InvalidInputError(f"sensor must be 'fast' or 'image', got {sensor!r}")
        if obs_mode == "image" and sensor != "image":
            raise InvalidInputError("obs_mode='image' needs sensor='image' (the observation is the rendered image)")
        if sensor != scn.sensor.mode:
            scn = scn.replace(sensor={"mode": sensor})
        self.scenario = scn
        self.obs_mode, self.action_mode, self.render_mode, self.render_camera = obs_mode, action_mode, render_mode, render_camera
        self.max_linear_speed = positive(max_linear_speed, "max_linear_speed")
        self.max_angular_speed = positive(max_angular_speed, "max_angular_speed")
        self.success_tol_m = positive(success_tol_mm, "success_tol_mm") / 1e3
        self.success_tol_rad = math.radians(positive(success_tol_deg, "success_tol_deg"))
        self.success_hold_s = positive(success_hold_s, "success_hold_s", strict=False)
        self.lost_timeout_s = positive(lost_timeout_s, "lost_timeout_s")
        self.success_bonus = float(finite_vector([success_bonus], "success_bonus", 1)[0])
        self.weights = {name: positive(w, f"{name}_weight", strict=False) for name, w in
                        (("position", position_weight), ("orientation", orientation_weight), ("effort", effort_weight))}
        self._horizon = None if horizon_steps is None else int(positive(horizon_steps, "horizon_steps"))

        self._session = s = build_session(scn, motion=motion, track_peaks=False)
        self._loop, self._world, self._kin = s.loop, s.world, s.kin
        self._resolver, self._limits = s.resolver, s.limits
        self._v_lim = np.asarray(self._limits.velocity, dtype=float)
        self._twist_scale = np.array([self.max_linear_speed] * 3 + [self.max_angular_speed] * 3)
        self._set_render_fps(scn.timing.control_dt)
        self._overview = OverviewRenderer(self._world.model)
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.observation_space = self._observation_space()
        self._desired = s.T_cam_tob_desired
        self._last_e = np.zeros(6)
        self._true_e = np.zeros(6)
        self._tracked = False
        # the camera's goal pose seen from the world, c*M_w = T_cam_tob_desired (T_world_tob)^-1,
        # so that c*M_c = c*M_w T_world_cam
        self._T_goal_world = TobPoseCache(lambda T_world_tob: self._desired @ invert_pose(T_world_tob))
        self._inside_since = None
        self._lost_since = None
        self._steps = 0
        self._start_cost = 0.0

    @classmethod
    def _default_scenario(cls) -> str:
        return DEFAULT_SCENARIO

    def _observation_space(self) -> spaces.Box:
        cfg, lim = self._world.config, self._limits
        lo_q, hi_q = np.asarray(lim.lower, dtype=float), np.asarray(lim.upper, dtype=float)
        inf6, v_lim = np.full(6, np.inf), np.asarray(lim.velocity, dtype=float)
        if self.obs_mode == "pose":
            lo = np.concatenate([-inf6[:3], np.full(3, -np.pi), [0.0, 0.0], lo_q, -v_lim])
            hi = np.concatenate([inf6[:3], np.full(3, np.pi), [1.0, np.inf], hi_q, v_lim])
            return spaces.Box(lo, hi, dtype=np.float64)
        if self.obs_mode == "features":
            w, h = cfg.width_px, cfg.height_px
            lo = np.concatenate([np.full(12, -0.5), np.zeros(6)])
            hi = np.concatenate([np.tile([w - 0.5, h - 0.5], 6), np.ones(6)])
            return spaces.Box(lo, hi, dtype=np.float64)
        if self.obs_mode == "image":
            size = self.scenario.sensor.observation_image_size_px
            w, h = (cfg.width_px, cfg.height_px) if size is None else size
            return spaces.Box(0, 255, (h, w, 1), np.uint8)
        quat = np.ones(4)
        lo = np.concatenate([-inf6[:3], np.full(3, -np.pi), lo_q, -v_lim, -inf6[:3], -quat, -inf6[:3], -quat])
        hi = np.concatenate([inf6[:3], np.full(3, np.pi), hi_q, v_lim, inf6[:3], quat, inf6[:3], quat])
        return spaces.Box(lo, hi, dtype=np.float64)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = check_options(options, ("initial_state", "q0"), self._name)
        s = self._session
        if "q0" in options:
            q0 = self._kin.check_q(options["q0"])
            if not self._limits.contains(q0):
                raise InvalidInputError("options['q0'] is outside the joint limits")
        elif "initial_state" in options:
            state = options["initial_state"]
            state = PAPER_INITIAL_STATE if isinstance(state, str) and state == "paper" else state
            state = finite_vector(state, "options['initial_state']", 6)
            ik = solve_ik(self._kin, state_to_pose(state), q0=s.q_goal)
            if not ik.success:
                raise InvalidInputError(f"options['initial_state'] {list(state)} is not reachable: {ik.message}")
            q0 = ik.q
        else:
            q0 = s.start_q(self.np_random)
        s.reset(q0, int(self.np_random.integers(2**63 - 1)))
        self._last_e = np.zeros(6)
        self._inside_since = None
        self._lost_since = None
        self._steps = 0
        self._update_estimate()
        errors = self._update_truth()
        self._start_cost = self._pose_cost(*errors)
        return self._observation(), self._info(errors, False, False, False, self._terms(errors, 0.0, False, 0))

    # ------------------------------------------------------------------ step
    def step(self, action):
        a, nonfinite = apply_action(self._loop, self._resolver, action, self.action_mode, self._twist_scale,
                                    self._v_lim)
        self._loop.run_cycle()
        self._steps += 1
        tracked = self._update_estimate()
        t = self._loop.time
        errors = pos, rot = self._update_truth()
        inside = pos < self.success_tol_m and rot < self.success_tol_rad
        if inside and self._inside_since is None:
            self._inside_since = t
        elif not inside:
            self._inside_since = None
        success = self._success(t)
        if tracked:
            self._lost_since = None
        elif self._lost_since is None:
            self._lost_since = t
        lost = self._lost_since is not None and t - self._lost_since >= self.lost_timeout_s - 1e-9 and not success
        terms = self._terms(errors, float(a @ a), success, self._steps_left() if lost else 0)
        reward = sum(terms.values())
        info = self._info(errors, success, nonfinite, lost, terms)
        return self._observation(), float(reward), bool(success or lost), False, info

    def _success(self, t: float) -> bool:
        return self._inside_since is not None and t - self._inside_since >= self.success_hold_s - 1e-9

    def _steps_left(self) -> int:
        horizon = self._horizon
        if horizon is None:
            # gym.make gives the env a spec without the step limit (TimeLimit holds it): the registry has it
            registered = gym.spec(self.spec.id).max_episode_steps if self.spec is not None else None
            horizon = registered or 500
        return max(horizon - self._steps, 0)

    def _pose_cost(self, pos: float, rot: float) -> float:
        """The position and orientation terms' cost (>= 0) of an error."""
        return self.weights["position"] * pos / POSITION_SCALE_M + self.weights["orientation"] * rot / ORIENTATION_SCALE_RAD

    def _terms(self, errors, effort: float, success: bool, steps_left: int) -> dict:
        pos, rot = errors
        return {
            "reward_position": -self.weights["position"] * pos / POSITION_SCALE_M,
            "reward_orientation": -self.weights["orientation"] * rot / ORIENTATION_SCALE_RAD,
            "reward_effort": -self.weights["effort"] * effort,
            "reward_success": self.success_bonus if success else 0.0,
            "reward_lost": -self._start_cost * steps_left,
        }

    # ------------------------------------------------------------------ observation
    def _update_estimate(self) -> bool:
        res = self._loop.frame.result
        if res.status in USABLE:
            self._last_e = pbvs_error(res.T_cam_tob, self._desired)[0]
            self._tracked = True
        else:
            self._tracked = False
        return self._tracked

    def _update_truth(self) -> tuple[float, float]:
        """The true PBVS error of the present state (for the reward, info and the state
        observation, once per step); returns its position (m) and rotation (rad) norms."""
        self._true_e = e = error_of_pose(self._T_goal_world(self._world) @ self._world.T_world_cam())
        return norm3(e[:3]), norm3(e[3:])

    def _observation(self):
        w, loop = self._world, self._loop
        if self.obs_mode == "pose":
            return np.concatenate([self._last_e, [float(self._tracked), loop.frame_age_s], w.q, w.qd])
        if self.obs_mode == "features":
            res = loop.frame.result
            uv = np.concatenate([res.uv_left, res.uv_right])  # (6, 2), LED order per view
            valid = np.all(np.isfinite(uv), axis=1)
            space = self.observation_space
            px = np.clip(np.where(np.isfinite(uv), uv, 0.0).ravel(), space.low[:12], space.high[:12])
            return np.concatenate([px, valid.astype(float)])
        if self.obs_mode == "image":
            img = loop.frame.image
            h, w_px = self.observation_space.shape[:2]
            if img.shape[:2] != (h, w_px):
                img = cv2.resize(img, (w_px, h), interpolation=cv2.INTER_AREA)
            return img.reshape(h, w_px, 1).copy()
        T_tob, T_f = w.T_world_tob, w.T_world_flange()
        return np.concatenate([self._true_e, w.q, w.qd, T_tob[:3, 3], matrix_to_quat_wxyz(T_tob[:3, :3]),
                               T_f[:3, 3], matrix_to_quat_wxyz(T_f[:3, :3])])

    def _info(self, errors, success: bool, nonfinite: bool, lost: bool, terms: dict) -> dict:
        pos, rot = errors
        if self._tracked:
            est_pos, est_rot = norm3(self._last_e[:3]) * 1e3, math.degrees(norm3(self._last_e[3:]))
        else:
            est_pos = est_rot = float("nan")
        return {
            "true_position_error_mm": pos * 1e3,
            "true_orientation_error_deg": math.degrees(rot),
            "estimated_position_error_mm": est_pos,
            "estimated_orientation_error_deg": est_rot,
            "is_success": bool(success),
            "tracking": self._loop.frame.result.status,
            "tracked": bool(self._tracked),
            "lost": bool(lost),
            "sim_time_s": float(self._loop.time),
            "action_nonfinite": bool(nonfinite),
            "frames_dropped": int(self._loop.frames_dropped),
            **terms,
        }

    # ------------------------------------------------------------------ render
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.render_camera == "psvs":
            img = self._session.complex_image()
            return np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img
        return self._overview.render(self._world.data)

    def close(self):
        self._session.close()
        self._overview.close()

    # ------------------------------------------------------------------ for policies
    @property
    def twist_scale(self) -> np.ndarray:
        """(6,) physical twist (m/s, rad/s) of action 1.0 per axis in ``"twist"`` mode."""
        return self._twist_scale.copy()

    @property
    def session(self):
        """The scenario's session (world, kinematics, loop, sensor, belief): for baselines and tools."""
        return self._session
