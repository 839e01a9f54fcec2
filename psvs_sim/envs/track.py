"""``psvs_sim/Track-v1``: keep a moving TOB at the servo goal while an operator drives it along a path.

## Description

The teach phase of the paper's paradigm 2 (Section VI-E, Fig. 17) as a control task. It is
``psvs_sim/Servo-v1`` (same scenario layer, arm, PSVS, sensor, multi-rate loop, Ruckig
limits, action and observation spaces; :class:`psvs_sim.envs.servo.ServoEnv`) with the TOB
moving: a simulated operator (:class:`psvs_sim.teach.operator.Operator`, seeded by
``reset(seed=...)``) drives its pin along the scenario's ``target_motion`` shape (default
scenario ``"paradigm2"``: the trapezium piece's edges) with human-like speed, pauses at
corners, tremor and wobble. The TOB is put at the operator's pose at every camera exposure
and at the end of every step (the loop's :class:`psvs_sim.sim.disturbances.MovingTarget`
hook). One step is one control cycle of the scenario's ``timing.control_dt_s`` (paradigm 2:
70 ms, the paper's teaching cycle).

## Action space

As Servo-v1: ``Box(-1, 1, (6,), float32)``, ``action_mode`` ``"twist"`` (camera twist,
scaled by ``max_linear_speed`` m/s and ``max_angular_speed`` rad/s) or ``"joint"``. Wrong
shape: ``InvalidInputError``; non-finite: the arm brakes, ``info["action_nonfinite"]``.

## Observation space

As Servo-v1 (``obs_mode`` ``"pose"`` (20,), ``"features"`` (18,), ``"image"`` (H, W, 1)
uint8, ``"state"`` (32,) with the TOB's true pose), with the same per-index table.

## Rewards

As Servo-v1, each term in ``info``: ``reward_position`` and ``reward_orientation`` (the TRUE
camera-to-TOB error against the goal), ``reward_effort``, ``reward_success``
(``+completion_bonus``, 10, on the step the operator finishes with the TOB tracked) and
``reward_lost`` (an episode ended by losing the TOB costs the larger of the start error's
and the final error's position and orientation terms once per step left).

## Starting state

The arm at rest at the paper's final state (the servo goal of paradigm 1), the TOB at the
start of the path (at the goal, up to the hand's tremor and wobble). Each ``reset(seed=s)``
draws a new operator motion from ``s``: the one :func:`psvs_sim.teach.teach.make_operator` makes
with the seed ``np.random.default_rng(s).integers(2**63 - 1)`` (the first draw of the env's
generator), so any episode's motion can be rebuilt from its seed. ``options={"q0": q}``
starts from joint angles.

## Episode end

Terminated when the operator has finished the path (``info["is_success"]`` True) or when
the TOB has not been tracked for ``lost_timeout_s`` (1 s). Truncated by ``TimeLimit``
(``max_episode_steps`` = 1300 as registered; the default trapezium takes about 950 steps).

## Info

Servo-v1's keys (the errors are against the goal relative to the moving TOB) plus
``path_time_s`` (operator time), ``path_duration_s`` and ``path_progress`` (0..1).

## Arguments

``scenario`` (default ``"paradigm2"``) and overrides of its fields, ``shape``
(``"trapezium"``, ``"circle"``, ``"curve"``: the scenario's operator shape), ``operator`` (an
:class:`~psvs_sim.teach.operator.OperatorParams`), ``completion_bonus``, and the Servo-v1
arguments (``obs_mode``, ``action_mode``, ``sensor``, ``render_mode``, ``render_camera``,
scales, weights, ``lost_timeout_s``).

## Version History

* v1: scenarios; the moving target is a loop hook (v0 wrapped the loop); reward terms in
  ``info`` and a penalty for losing the TOB (counted to the registered 1300 steps, as
  documented; until 2026-12 it counted to 500); Servo-v1's observation changes;
  ``render_fps`` = 1 / step (v0 said 36 fps for 70 ms steps, so its videos played 2.5x fast).
* v0: initial release.
"""

from __future__ import annotations

import gymnasium as gym

from psvs_sim.envs.base import check_options
from psvs_sim.envs.servo import ServoEnv
from psvs_sim.errors import InvalidInputError
from psvs_sim.scenario.model import OPERATOR_SHAPES
from psvs_sim.teach.operator import OperatorParams
from psvs_sim.teach.teach import OperatorMotion, make_operator


class TrackEnv(ServoEnv):
    _name = "Track-v1"

    def __init__(self, scenario=None, *, shape: str | None = None, operator=None, completion_bonus: float = 10.0,
                 **kwargs):
        for key in ("success_tol_mm", "success_tol_deg", "success_hold_s", "success_bonus"):
            if key in kwargs:
                raise InvalidInputError(f"Track-v1 has no argument {key!r}: its episode ends with the path")
        if shape is not None:
            if shape not in OPERATOR_SHAPES:
                raise InvalidInputError(f"shape must be one of {list(OPERATOR_SHAPES)}, got {shape!r}")
            kwargs["disturbances"] = {**kwargs.get("disturbances", {}),
                                      "target_motion": {"kind": "operator", "shape": shape}}
        self._motion = OperatorMotion()
        super().__init__(scenario, motion=self._motion, **kwargs)
        motion = self.scenario.disturbances.target_motion
        if motion.kind != "operator":
            raise InvalidInputError(f"Track-v1 needs a scenario whose target_motion is 'operator', got {motion.kind!r}")
        self.shape = motion.shape
        self.operator_params = OperatorParams() if operator is None else operator
        self.completion_bonus = float(completion_bonus)
        self._make_operator(0)

    @classmethod
    def _default_scenario(cls) -> str:
        return "paradigm2"

    @property
    def operator(self):
        return self._motion.operator

    def _make_operator(self, seed: int) -> None:
        self._motion.operator = make_operator(self._world.model, self._session.T_world_tob, self.shape,
                                              self.operator_params, seed)[0]

    def reset(self, *, seed=None, options=None):
        options = check_options(options, ("q0",), self._name)
        # The operator is drawn from the env's generator (seeded here by gymnasium).
        gym.Env.reset(self, seed=seed)
        self._make_operator(int(self.np_random.integers(2**63 - 1)))
        # ServoEnv.reset would reseed the generator again from ``seed``: pass None to keep the stream.
        return super().reset(seed=None, options=options)

    def _success(self, t: float) -> bool:
        return False  # no convergence success: Track ends with the path (step)

    def _terms(self, errors, effort: float, success: bool, steps_left: int) -> dict:
        terms = super()._terms(errors, effort, success, 0)
        if steps_left:
            terms["reward_lost"] = -max(self._start_cost, self._pose_cost(*errors)) * steps_left
        return terms

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        lost = info["lost"]
        t = self._loop.time
        finished = t >= self.operator.duration - 1e-9
        success = finished and not lost and info["tracked"]
        if success:
            reward += self.completion_bonus
            info["reward_success"] = self.completion_bonus
        info.update(is_success=bool(success), path_time_s=float(t), path_duration_s=float(self.operator.duration),
                    path_progress=float(min(t / self.operator.duration, 1.0)))
        return obs, float(reward), bool(lost or finished), truncated, info
