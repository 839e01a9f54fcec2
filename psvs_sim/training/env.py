"""The env a learner trains on: a Servo or Track task, its observation scaled, its action
optionally a residual over PBVS; one value that any process (an SB3 run, an RLlib worker)
turns into the same env."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

from psvs_sim.errors import InvalidInputError
from psvs_sim.training.observation import ScaledObservation, observation_scaling
from psvs_sim.training.record import PolicyRecord
from psvs_sim.training.residual import ResidualPBVS

TASKS = {"servo": "psvs_sim/Servo-v1", "track": "psvs_sim/Track-v1"}
OBS_MODES = ("pose", "features", "image")
#: An image policy's observation (W, H) px: the area-averaged complex image (NatureCNN's size).
IMAGE_SIZE_PX = (84, 84)


@dataclass(frozen=True)
class TrainingEnv:
    """What the learner's env is. ``scenario``: a bundled scenario's name or a scenario file
    (None: the task's default); ``residual_gain``: PBVS's gain under a residual policy, or
    None; ``image_size_px``: (W, H) of image observations."""

    task: str = "servo"
    obs_mode: str = "pose"
    scenario: str | None = None
    residual_gain: float | None = None
    image_size_px: tuple[int, int] = IMAGE_SIZE_PX

    def __post_init__(self):
        if self.task not in TASKS:
            raise InvalidInputError(f"--task must be one of {list(TASKS)}, got {self.task!r}")
        if self.obs_mode not in OBS_MODES:
            raise InvalidInputError(f"--obs must be one of {list(OBS_MODES)}, got {self.obs_mode!r}")
        if self.residual_gain is not None:
            if self.obs_mode != "pose":
                raise InvalidInputError(f"--residual adds PBVS's action, which needs --obs pose, not {self.obs_mode!r}")
            if isinstance(self.residual_gain, bool) or not self.residual_gain > 0:
                raise InvalidInputError(f"the residual's PBVS gain must be > 0, got {self.residual_gain!r}")

    @property
    def env_id(self) -> str:
        return TASKS[self.task]

    def make(self, **kwargs) -> gym.Env:
        """The env (through ``gym.make``: Gymnasium's checks and ``TimeLimit``), wrapped;
        ``kwargs`` go to ``gym.make`` (``max_episode_steps``, ``render_mode``)."""
        options = {"obs_mode": self.obs_mode, **kwargs}
        if self.scenario is not None:
            options["scenario"] = self.scenario
        if self.obs_mode == "image":
            options["sensor"] = {"mode": "image", "observation_image_size_px": list(self.image_size_px)}
        env = gym.make(self.env_id, **options)
        if self.residual_gain is not None:
            env = ResidualPBVS(env, self.residual_gain)
        scaling = observation_scaling(self.obs_mode, env.observation_space)
        return env if scaling is None else ScaledObservation(env, *scaling)

    def record(self, env: gym.Env, algo: str) -> PolicyRecord:
        """The record of a policy of ``algo`` trained on ``env`` (one :meth:`make` gave)."""
        scaled = env if isinstance(env, ScaledObservation) else None
        base = env.unwrapped
        return PolicyRecord(
            algo, self.env_id, self.obs_mode, base.action_mode, tuple(base.observation_space.shape),
            None if scaled is None else tuple(scaled.offset.tolist()),
            None if scaled is None else tuple(scaled.scale.tolist()),
            self.residual_gain, base.scenario.name)
