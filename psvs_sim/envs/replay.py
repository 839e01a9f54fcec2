"""``psvs_sim/Replay-v1``: a tool on the arm follows a taught path in real time.

## Description

The replay phase of the paper's paradigm 2 (Section VI-E, Fig. 17) as a control task. A
taught path (a :class:`~psvs_sim.pathfile.TaughtPath`, a path file, or by default the
noise-free path of the simulated operator on ``shape``) is planned once as ``psvs-sim
replay`` does (:func:`psvs_sim.teach.replay_plan.plan_replay`: resampling to the cycle, speed
factor, IK, reachability and limit checks, smoothing within the limits); the agent then
moves the tool along it. One step is one control cycle (28 ms) of CONTROL's multi-rate loop
(:class:`psvs_sim.sim.loop.ServoLoop`, 2 ms physics, built without a camera) with the same
Ruckig velocity-interface limits and action rule as Servo-v1
(:func:`psvs_sim.sim.actions.apply_action`). The robot and the mounted PSVS (which fixes the
``taught`` tool frame) are the scenario's when ``scenario`` is given, else the path file's.

## Action space

``Box(-1, 1, (6,), float32)``; values outside [-1, 1] are clipped.

| action_mode | meaning of a[i] | scaling |
| --- | --- | --- |
| ``"joint"`` (default) | joint velocities q1..q6 | each joint's velocity limit |
| ``"twist"`` | tool twist (vx, vy, vz, wx, wy, wz) in the tool frame | ``max_linear_speed`` m/s (0.1), ``max_angular_speed`` rad/s (0.3) |

Wrong shape, complex or non-numeric: ``InvalidInputError``. Non-finite actions never reach
the actuators: the arm brakes within its limits and ``info["action_nonfinite"]`` is True.

## Observation space

``Box((20 + 7 K,), float64)``:

| index | observation | unit | bounds |
| --- | --- | --- | --- |
| 0:3 | tool position in the base frame | m | unbounded |
| 3:7 | tool orientation quaternion (w, x, y, z) | - | [-1, 1] |
| 7:7+7K | the next K path samples (reference tool poses at the next K cycles, same layout; the last one repeated at the end) | m, - | as 0:7 |
| 7+7K:13+7K | q | rad | the joint limits |
| 13+7K:19+7K | qd | rad/s | unbounded |
| 19+7K | path progress | - | [0, 1] |

## Rewards

From the tool's true pose against the path's reference at the current cycle, each term in
``info``: ``reward_position`` ``-|p_err| / 0.01 m``, ``reward_orientation``
``-|theta_err| / 0.05 rad``, ``reward_effort`` ``-0.01 |a|^2``, ``reward_success``
``+success_bonus`` (10) when the path is completed with every position error below
``success_tol_mm`` (2 mm).

## Starting state

The arm at rest at the inverse kinematics of the path's first sample (``reset`` takes a
seed for API compatibility; the task is deterministic).

## Episode end

Terminated at the end of the path (``info["is_success"]``: the maximum position error stayed
below ``success_tol_mm``), or when the position error exceeds ``abort_mm`` (50 mm).
Truncated by ``TimeLimit`` (``max_episode_steps`` = 2000 = 56 s as registered; the default
trapezium path takes about 2400 cycles, so pass ``max_episode_steps=2600`` to ``gym.make``
to replay it whole).

## Info

``position_error_mm``, ``orientation_error_deg``, ``max_position_error_mm`` (so far),
``is_success``, ``sim_time_s``, ``path_index``, ``action_nonfinite``.

## Arguments

``path``, ``shape``, ``scenario`` (None: the path file's robot and PSVS) and overrides of its
fields, ``tool`` (``"taught"``/``"pin"``), ``K`` (5), ``speed`` (1.0), ``action_mode``, scales
and tolerances above, ``render_mode`` (``"rgb_array"``: the ``overview`` camera of the scene).

## Version History

* v1: scenarios; the Servo-v1 action rule (v0 had a copy of it); reward terms in ``info``;
  bounded observation space; ``render_fps`` = 1 / step.
* v0: initial release.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from psvs_sim.control.dls import CameraTwistResolver
from psvs_sim.envs.base import BaseEnv, OverviewRenderer, check_options, scenario_of
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import matrix_to_quat_wxyz, pose_error
from psvs_sim.pathfile import TaughtPath, load_path
from psvs_sim.scenario import Timing, load_scenario
from psvs_sim.sim.actions import apply_action
from psvs_sim.sim.loop import ServoLoop
from psvs_sim.sim.world import build_world
from psvs_sim.teach.replay_plan import plan_replay, replay_setup
from psvs_sim.teach.teach import RECORD_CYCLE_S, make_operator
from psvs_sim.validation import int_in_range, positive

ACTION_MODES = ("joint", "twist")


def _pose7(T: np.ndarray) -> np.ndarray:
    return np.concatenate([T[:3, 3], matrix_to_quat_wxyz(T[:3, :3])])


def default_path(shape: str = "trapezium", seed: int = 0) -> TaughtPath:
    """The simulated operator's noise-free TOB path on ``shape``, sampled every 70 ms (no teaching run)."""
    scn = load_scenario("paradigm2")
    world = build_world(scn.robot, scn.true_config(), scn.target)
    op = make_operator(world.model, scn.T_world_tob(), shape, None, seed)[0]
    t = np.arange(0.0, op.duration, RECORD_CYCLE_S)
    prov = {"created_by": "psvs_sim.envs.replay.default_path", "shape": shape, "seed": seed,
            "robot": scn.robot, "psvs_config": world.config.to_dict(), "operator": op.params.to_dict()}
    return TaughtPath.from_poses(t, op.poses(t), RECORD_CYCLE_S, prov)


class ReplayEnv(BaseEnv):
    def __init__(self, path=None, shape: str = "trapezium", tool: str = "taught", K: int = 5, speed: float = 1.0,
                 action_mode: str = "joint", max_linear_speed: float = 0.1, max_angular_speed: float = 0.3,
                 success_tol_mm: float = 2.0, abort_mm: float = 50.0, success_bonus: float = 10.0,
                 render_mode: str | None = None, scenario=None, **scenario_fields):
        if action_mode not in ACTION_MODES:
            raise InvalidInputError(f"action_mode must be one of {list(ACTION_MODES)}, got {action_mode!r}")
        if render_mode not in (None, "rgb_array"):
            raise InvalidInputError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.K = int_in_range(K, "K", 1, 1000)
        self.action_mode, self.render_mode = action_mode, render_mode
        self.success_tol_m = positive(success_tol_mm, "success_tol_mm") / 1e3
        self.abort_m = positive(abort_mm, "abort_mm") / 1e3
        self.success_bonus = float(success_bonus)
        scn = scenario_of(scenario, scenario_fields, "paradigm2") if scenario is not None or scenario_fields else None
        self.scenario = scn
        if path is None:
            taught = default_path(shape)
        elif isinstance(path, TaughtPath):
            taught = path
        else:
            taught = load_path(path)
        self.taught = taught
        kin, world, T_flange_tool, T_tob_tool, q_seed = replay_setup(taught, tool, scenario=scn)
        self.plan = plan_replay(taught, kin, T_flange_tool, T_tob_tool, q_seed, speed=speed)
        self._kin, self._world = kin, world
        timing = Timing(physics_dt=scn.timing.physics_dt if scn is not None else Timing().physics_dt,
                        control_dt=self.plan.cycle_s)
        self._loop = ServoLoop(world, kin.limits, None, np.random.default_rng(0), timing=timing, track_peaks=False)
        self._set_render_fps(self.plan.cycle_s)
        self._resolver = CameraTwistResolver(kin, T_flange_tool, kin.limits.lower, kin.limits.upper)
        self._v_lim = np.asarray(kin.limits.velocity, dtype=float)
        self._twist_scale = np.array([positive(max_linear_speed, "max_linear_speed")] * 3
                                     + [positive(max_angular_speed, "max_angular_speed")] * 3)
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.observation_space = self._observation_space()
        self._refs7 = np.array([_pose7(T) for T in self.plan.tool_targets])
        self._k = 0
        self._max_err = 0.0
        self._overview = OverviewRenderer(world.model)

    def _observation_space(self) -> spaces.Box:
        inf3, quat = np.full(3, np.inf), np.ones(4)
        lo7, hi7 = np.concatenate([-inf3, -quat]), np.concatenate([inf3, quat])
        lim = self._kin.limits
        lo = np.concatenate([lo7, np.tile(lo7, self.K), lim.lower, -np.full(6, np.inf), [0.0]])
        hi = np.concatenate([hi7, np.tile(hi7, self.K), lim.upper, np.full(6, np.inf), [1.0]])
        return spaces.Box(lo.astype(np.float64), hi.astype(np.float64), dtype=np.float64)

    # ------------------------------------------------------------------ helpers
    def tool_pose(self) -> np.ndarray:
        return self._kin.forward(self._world.q, "flange") @ self.plan.T_flange_tool

    def _errors(self) -> tuple[float, float]:
        return pose_error(self.tool_pose(), self.plan.tool_targets[self._k])

    def _observation(self) -> np.ndarray:
        M = len(self._refs7)
        idx = np.minimum(np.arange(self._k + 1, self._k + 1 + self.K), M - 1)
        w = self._world
        return np.concatenate([_pose7(self.tool_pose()), self._refs7[idx].ravel(), w.q, w.qd,
                               [self._k / (M - 1)]])

    def _terms(self, errors, effort: float, success: bool) -> dict:
        pos, rot = errors
        return {"reward_position": -pos / 0.01, "reward_orientation": -rot / 0.05, "reward_effort": -0.01 * effort,
                "reward_success": self.success_bonus if success else 0.0}

    def _info(self, errors, success: bool, nonfinite: bool, terms: dict) -> dict:
        pos, rot = errors
        return {"position_error_mm": pos * 1e3, "orientation_error_deg": float(np.degrees(rot)),
                "max_position_error_mm": self._max_err * 1e3, "is_success": bool(success),
                "sim_time_s": float(self._loop.time), "path_index": int(self._k), "action_nonfinite": bool(nonfinite),
                **terms}

    # ------------------------------------------------------------------ API
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        check_options(options, (), "Replay-v1")
        self._loop.reset(self.plan.q[0], self._world.T_world_tob, 0)
        self._k = 0
        self._max_err = 0.0
        errors = self._errors()
        return self._observation(), self._info(errors, False, False, self._terms(errors, 0.0, False))

    def step(self, action):
        a, nonfinite = apply_action(self._loop, self._resolver, action, self.action_mode, self._twist_scale,
                                    self._v_lim)
        self._loop.run_cycle()
        self._k = min(self._k + 1, len(self._refs7) - 1)
        errors = pos, _ = self._errors()
        self._max_err = max(self._max_err, pos)
        finished = self._k == len(self._refs7) - 1
        success = finished and self._max_err < self.success_tol_m
        terms = self._terms(errors, float(a @ a), success)
        terminated = finished or pos > self.abort_m
        return (self._observation(), float(sum(terms.values())), bool(terminated), False,
                self._info(errors, success, nonfinite, terms))

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._overview.render(self._world.data)

    def close(self):
        self._overview.close()


class ReplayPolicy:
    """Baseline for Replay-v0 (``action_mode="joint"``): the plan's joint velocity plus a proportional correction.

    ``qd = qd_ref[k+1] + gain (q_ref[k+1] - q)``, normalised by the velocity limits; the
    reference is the env's plan (the path is the user's own, so it is known).
    """

    def __init__(self, env, gain: float = 4.0):
        base = env.unwrapped
        if base.action_mode != "joint":
            raise InvalidInputError("ReplayPolicy needs action_mode='joint'")
        self.plan, self.K, self.gain, self.v_lim = base.plan, base.K, float(gain), base._v_lim

    def __call__(self, obs) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float64)
        M = len(self.plan.tau_s)
        k = int(round(o[-1] * (M - 1)))
        j = min(k + 1, M - 1)
        q = o[7 + 7 * self.K:13 + 7 * self.K]
        qd = self.plan.qd[j] + self.gain * (self.plan.q[j] - q)
        return np.clip(qd / self.v_lim, -1.0, 1.0).astype(np.float32)
