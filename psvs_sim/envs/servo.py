"""``psvs_sim/Servo-v0``: pose-based visual servoing of the PUMA 761 toward the LED target.

## Description

The PSVS on the arm's flange sees the TOB (three red LEDs); the task is the paper's
paradigm 1 (Section VI-E): bring the camera to the pose where the TOB frame is parallel
to the camera frame, 550 mm along the camera Z axis. One step is one 28 ms control cycle
of the multi-rate simulation (:mod:`psvs_sim.sim.loop`): 14 physics steps of 2 ms, camera
frames at 60 Hz available after their processing latency, the action applied to the arm
through damped least squares and the Ruckig limits (velocity, acceleration, jerk, position)
whatever the action mode. The TOB is fixed at the paradigm-1 placement.

## Action space

``Box(-1, 1, (6,), float32)``; values outside [-1, 1] are clipped.

| action_mode | meaning of a[i] | scaling |
| --- | --- | --- |
| ``"twist"`` (default) | camera twist (vx, vy, vz, wx, wy, wz), camera frame | ``max_linear_speed`` m/s (0.05), ``max_angular_speed`` rad/s (0.05) |
| ``"joint"`` | joint velocities q1..q6 | each joint's velocity limit |

A wrong shape raises ``InvalidInputError``. A non-finite action (NaN, inf) never reaches
the actuators: the step brakes the arm (zero velocity target, within the limits) and
``info["action_nonfinite"]`` is True.

## Observation space

| obs_mode | shape, dtype | content |
| --- | --- | --- |
| ``"pose"`` (default) | (20,) float64 | estimated PBVS error ``e = (c*t_c [m], theta*u(c*R_c) [rad])`` (6), tracked (1: 1.0 if the newest frame gave a pose, else 0.0 and ``e`` is the last pose seen), frame age [s] (1), q [rad] (6), qd [rad/s] (6) |
| ``"features"`` | (18,) float64 | the six LED pixels ``(u, v)`` of the newest frame, left view LEDs 0-2 then right view (12, 0 where unknown), and their validity (6) |
| ``"image"`` | (480, 640) uint8 | the newest complex image (forces the rendered sensor) |
| ``"state"`` | (32,) float64 | privileged truth: true PBVS error (6), q (6), qd (6), TOB pose in the base frame (xyz m + quaternion wxyz, 7), flange pose (7) |

## Rewards

``r = -(|t_err| / 0.1 m + |theta_err| / 0.5 rad) - 0.01 |a|^2``, from the TRUE camera-to-TOB
error (``e`` computed from the simulated poses), plus ``success_bonus`` (10) on the step
that reaches success.

## Starting state

With ``options=None`` a random start: the camera displaced from its goal pose by a
translation uniform in +-``start_translation_m`` (0.08, 0.08, 0.12) m and a rotation with
each theta*u component uniform in +-``start_rotation_deg`` (8) deg, resampled until the
inverse kinematics succeeds, every joint is 0.05 rad inside its limits, the camera
Jacobian's manipulability is at least ``min_start_manipulability`` (0.2; the goal posture
has 0.30, and the arm stretched further out cannot follow the camera's straight path fast
enough to keep the TOB in view) and all three LEDs are inside both views with a 30 px
margin. ``options={"initial_state": (x, y, z mm, thx, thy, thz deg)}`` starts from that
flange state (``"paper"`` for the paper's initial state); ``options={"q0": q}`` from joint
angles. The arm starts at rest.

## Episode end

Terminated on success: the true position error below ``success_tol_mm`` (1.0) and the
orientation error below ``success_tol_deg`` (0.5) for ``success_hold_s`` (0.28 s), or when
the target has not been tracked for ``lost_timeout_s`` (1.0 s). Truncated by ``TimeLimit``
(``max_episode_steps`` = 500 steps = 14 s).

## Info

``true_position_error_mm`` and ``true_orientation_error_deg`` (``|c*t_c|`` and ``theta`` of the
true PBVS error: the camera's distance and rotation from its goal pose),
``estimated_position_error_mm``, ``estimated_orientation_error_deg`` (the same from the
newest perceived pose; NaN when not tracked), ``is_success``, ``tracking`` (perception status
of the newest frame: found / partial / ambiguous / lost), ``tracked``, ``sim_time_s``,
``action_nonfinite``.

## Arguments

``obs_mode``, ``action_mode``, ``sensor`` (``"fast"``: exact LED projection + centroid
noise, default except for image observations; ``"image"``: rendered complex images),
``noise`` (default sensor noise, True), ``render_mode`` (``"rgb_array"``), ``render_camera``
(``"psvs"``: the complex image; ``"overview"``: an external view of the arm), the
tolerances and scales above, ``timing`` (:class:`psvs_sim.sim.loop.Timing`).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from psvs_sim.control.dls import manipulability
from psvs_sim.control.pbvs import error_of_pose, pbvs_error
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import invert_pose, make_pose, matrix_to_quat_wxyz, rotation_from_theta_u, state_to_pose
from psvs_sim.sim.servo import PAPER_INITIAL_STATE, T_CAM_TOB_DESIRED, USABLE, paradigm1_setup
from psvs_sim.sim.actions import apply_action
from psvs_sim.sim.sensing import TobPoseCache

OBS_MODES = ("pose", "features", "image", "state")
ACTION_MODES = ("twist", "joint")
RENDER_CAMERAS = ("psvs", "overview")
_VIEW_MARGIN_PX = 30.0


def _norm(v: np.ndarray) -> float:
    """Euclidean norm of a 1-D float array (``np.linalg.norm``'s result, without its checks)."""
    return math.sqrt(v @ v)


class ServoEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 36}

    def __init__(self, obs_mode: str = "pose", action_mode: str = "twist", sensor: str | None = None,
                 noise: bool = True, render_mode: str | None = None, render_camera: str = "psvs",
                 max_linear_speed: float = 0.05, max_angular_speed: float = 0.05,
                 success_tol_mm: float = 1.0, success_tol_deg: float = 0.5, success_hold_s: float = 0.28,
                 lost_timeout_s: float = 1.0, success_bonus: float = 10.0,
                 start_translation_m=(0.08, 0.08, 0.12), start_rotation_deg: float = 8.0,
                 min_start_manipulability: float = 0.2, timing=None):
        from psvs_sim.validation import finite_vector, positive

        for name, value, allowed in (("obs_mode", obs_mode, OBS_MODES), ("action_mode", action_mode, ACTION_MODES),
                                     ("render_camera", render_camera, RENDER_CAMERAS)):
            if value not in allowed:
                raise InvalidInputError(f"{name} must be one of {list(allowed)}, got {value!r}")
        if render_mode not in (None, "rgb_array"):
            raise InvalidInputError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        sensor = ("image" if obs_mode == "image" else "fast") if sensor is None else sensor
        if sensor not in ("fast", "image"):
            raise InvalidInputError(f"sensor must be 'fast' or 'image', got {sensor!r}")
        if obs_mode == "image" and sensor != "image":
            raise InvalidInputError("obs_mode='image' needs sensor='image' (the observation is the rendered image)")
        self.obs_mode, self.action_mode, self.render_mode, self.render_camera = obs_mode, action_mode, render_mode, render_camera
        self.max_linear_speed = positive(max_linear_speed, "max_linear_speed")
        self.max_angular_speed = positive(max_angular_speed, "max_angular_speed")
        self.success_tol_m = positive(success_tol_mm, "success_tol_mm") / 1e3
        self.success_tol_rad = np.radians(positive(success_tol_deg, "success_tol_deg"))
        self.success_hold_s = positive(success_hold_s, "success_hold_s", strict=False)
        self.lost_timeout_s = positive(lost_timeout_s, "lost_timeout_s")
        self.success_bonus = float(success_bonus)
        self.start_translation_m = finite_vector(start_translation_m, "start_translation_m", 3)
        self.start_rotation_rad = np.radians(positive(start_rotation_deg, "start_rotation_deg", strict=False))
        self.min_start_manipulability = positive(min_start_manipulability, "min_start_manipulability", strict=False)

        self._setup = paradigm1_setup(sensor, noise=noise, timing=timing, track_peaks=False)
        s = self._setup
        self._loop, self._world, self._kin = s.loop, s.world, s.kin
        self._resolver = s.controller.resolver
        self._limits = s.loop.limits
        self._v_lim = np.asarray(self._limits.velocity, dtype=float)
        self._twist_scale = np.array([self.max_linear_speed] * 3 + [self.max_angular_speed] * 3)
        self._T_cam_goal_world = None
        self._overview = None
        cfg = self._world.config
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        if obs_mode == "pose":
            self.observation_space = spaces.Box(-np.inf, np.inf, (20,), np.float64)
        elif obs_mode == "features":
            self.observation_space = spaces.Box(-np.inf, np.inf, (18,), np.float64)
        elif obs_mode == "image":
            self.observation_space = spaces.Box(0, 255, (cfg.height_px, cfg.width_px), np.uint8)
        else:
            self.observation_space = spaces.Box(-np.inf, np.inf, (32,), np.float64)
        self._q_goal = None
        self._last_e = np.zeros(6)
        self._true_e = np.zeros(6)
        # the camera's goal pose seen from the world, c*M_w = T_cam_tob_desired (T_world_tob)^-1,
        # so that c*M_c = c*M_w T_world_cam
        self._T_goal_world = TobPoseCache(lambda T_world_tob: T_CAM_TOB_DESIRED @ invert_pose(T_world_tob))
        self._inside_since = None
        self._lost_since = None

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        from psvs_sim.robot import solve_ik

        s = self._setup
        if self._q_goal is None:
            self._q_goal = solve_ik(self._kin, s.T_world_flange_goal, q0=s.q0).q
        options = {} if options is None else dict(options)
        unknown = set(options) - {"initial_state", "q0"}
        if unknown:
            raise InvalidInputError(f"unknown reset options {sorted(unknown)}; use 'initial_state' or 'q0'")
        if "q0" in options:
            q0 = self._kin.check_q(options["q0"])
            if not self._limits.contains(q0):
                raise InvalidInputError("options['q0'] is outside the joint limits")
        elif "initial_state" in options:
            state = PAPER_INITIAL_STATE if isinstance(options["initial_state"], str) and options["initial_state"] == "paper" \
                else options["initial_state"]
            ik = solve_ik(self._kin, state_to_pose(state), q0=self._q_goal)
            if not ik.success:
                raise InvalidInputError(f"options['initial_state'] {list(state)} is not reachable: {ik.message}")
            q0 = ik.q
        else:
            q0 = self._random_start()
        self._loop.reset(q0, s.T_world_tob, int(self.np_random.integers(2**63 - 1)))
        self._last_e = np.zeros(6)
        self._inside_since = None
        self._lost_since = None
        self._update_estimate()
        return self._observation(), self._info(self._update_truth(), False, False)

    def _random_start(self) -> np.ndarray:
        from psvs_sim.optics.projection import project_pinhole
        from psvs_sim.robot import solve_ik

        s, cfg = self._setup, self._world.config
        T_world_cam_goal = s.T_world_flange_goal @ cfg.T_flange_cam
        leds = self._world.target.led_positions()
        for _ in range(1000):
            dt = self.np_random.uniform(-1.0, 1.0, 3) * self.start_translation_m
            dr = self.np_random.uniform(-1.0, 1.0, 3) * self.start_rotation_rad
            T_cam = T_world_cam_goal @ make_pose(rotation_from_theta_u(dr), dt)
            T_cam_tob = invert_pose(T_cam) @ s.T_world_tob
            proj = project_pinhole(cfg, leds @ T_cam_tob[:3, :3].T + T_cam_tob[:3, 3])
            uv = proj.uv
            inside = (np.all(proj.visible) and np.all(uv[..., 0] > _VIEW_MARGIN_PX)
                      and np.all(uv[..., 0] < cfg.width_px - 1 - _VIEW_MARGIN_PX)
                      and np.all(uv[..., 1] > _VIEW_MARGIN_PX) and np.all(uv[..., 1] < cfg.height_px - 1 - _VIEW_MARGIN_PX))
            if not inside:
                continue
            ik = solve_ik(self._kin, T_cam @ invert_pose(cfg.T_flange_cam), q0=self._q_goal, restarts=0)
            if not (ik.success and np.all(self._limits.margin(ik.q) > 0.05)):
                continue
            if manipulability(self._resolver.camera_pose_and_jacobian(ik.q)[1]) >= self.min_start_manipulability:
                return ik.q
        raise RuntimeError("no random start pose with the TOB in both views was found in 1000 draws")

    # ------------------------------------------------------------------ step
    def step(self, action):
        a, nonfinite = apply_action(self._loop, self._resolver, action, self.action_mode, self._twist_scale,
                                    self._v_lim)
        self._loop.run_cycle()
        tracked = self._update_estimate()
        t = self._loop.time
        errors = pos, rot = self._update_truth()
        inside = pos < self.success_tol_m and rot < self.success_tol_rad
        if inside and self._inside_since is None:
            self._inside_since = t
        elif not inside:
            self._inside_since = None
        success = self._inside_since is not None and t - self._inside_since >= self.success_hold_s - 1e-9
        if tracked:
            self._lost_since = None
        elif self._lost_since is None:
            self._lost_since = t
        lost = self._lost_since is not None and t - self._lost_since >= self.lost_timeout_s - 1e-9
        reward = -(pos / 0.1 + rot / 0.5) - 0.01 * float(a @ a) + (self.success_bonus if success else 0.0)
        info = self._info(errors, success, nonfinite)
        return self._observation(), float(reward), bool(success or lost), False, info

    # ------------------------------------------------------------------ observation
    def _update_estimate(self) -> bool:
        res = self._loop.frame.result
        if res.status in USABLE:
            self._last_e = pbvs_error(res.T_cam_tob, T_CAM_TOB_DESIRED)[0]
            self._tracked = True
        else:
            self._tracked = False
        return self._tracked

    def _update_truth(self) -> tuple[float, float]:
        """The true PBVS error of the present state (for the reward, info and the state
        observation, once per step); returns its position (m) and rotation (rad) norms."""
        self._true_e = e = error_of_pose(self._T_goal_world(self._world) @ self._world.T_world_cam())
        return _norm(e[:3]), _norm(e[3:])

    def _observation(self):
        w, loop = self._world, self._loop
        if self.obs_mode == "pose":
            return np.concatenate([self._last_e, [float(self._tracked), loop.frame_age_s], w.q, w.qd])
        if self.obs_mode == "features":
            res = loop.frame.result
            uv = np.concatenate([res.uv_left, res.uv_right])  # (6, 2), LED order per view
            valid = np.all(np.isfinite(uv), axis=1)
            return np.concatenate([np.where(np.isfinite(uv), uv, 0.0).ravel(), valid.astype(float)])
        if self.obs_mode == "image":
            return loop.frame.image.copy()
        T_tob, T_f = w.T_world_tob, w.T_world_flange()
        return np.concatenate([self._true_e, w.q, w.qd, T_tob[:3, 3], matrix_to_quat_wxyz(T_tob[:3, :3]),
                               T_f[:3, 3], matrix_to_quat_wxyz(T_f[:3, :3])])

    def _info(self, errors: tuple[float, float], success: bool, nonfinite: bool) -> dict:
        pos, rot = errors
        if self._tracked:
            est_pos, est_rot = _norm(self._last_e[:3]) * 1e3, math.degrees(_norm(self._last_e[3:]))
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
            "sim_time_s": float(self._loop.time),
            "action_nonfinite": bool(nonfinite),
        }

    # ------------------------------------------------------------------ render
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.render_camera == "psvs":
            img = self._setup.complex_image()
            return np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img
        if self._overview is None:
            import mujoco

            self._overview = mujoco.Renderer(self._world.model, 480, 640)
        self._overview.update_scene(self._world.data, camera="overview")
        return self._overview.render().copy()

    def close(self):
        self._setup.close()
        if self._overview is not None:
            self._overview.close()
            self._overview = None

    # ------------------------------------------------------------------ for policies
    @property
    def twist_scale(self) -> np.ndarray:
        """(6,) physical twist (m/s, rad/s) of action 1.0 per axis in ``"twist"`` mode."""
        return self._twist_scale.copy()
