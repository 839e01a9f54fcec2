"""Residual learning over PBVS: the env receives PBVS's action plus the learner's.

With the learner's action ``a`` (in [-1, 1]) the wrapped env is stepped with
``PBVSPolicy(gain)(obs) + a`` (the env clips the sum to [-1, 1]), ``obs`` the env's newest
observation (``pose`` mode, ``twist`` actions). A learner whose output starts at zero
(:func:`psvs_sim.training.sb3` zero-initialises the last layer) therefore starts from a
policy that already succeeds, and learns only what PBVS misses: latency, dropped frames,
the jerk-limited arm's lag.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from psvs_sim.control.policy import PBVSPolicy


class ResidualPBVS(gym.Wrapper):
    """The env stepped with PBVS's action plus the learner's (module docstring);
    ``info["pbvs_action"]`` is PBVS's part of the step."""

    def __init__(self, env: gym.Env, gain: float = 1.0):
        super().__init__(env)
        self.pbvs = PBVSPolicy.for_env(env, gain)
        self._obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        base = self.pbvs(self._obs)
        obs, reward, terminated, truncated, info = self.env.step(residual_action(base, action))
        self._obs = obs
        info["pbvs_action"] = base
        return obs, reward, terminated, truncated, info


def residual_action(pbvs_action: np.ndarray, learned: np.ndarray) -> np.ndarray:
    """The action the env receives: PBVS's plus the learner's (the env clips it)."""
    return np.asarray(pbvs_action, dtype=np.float64) + np.asarray(learned, dtype=np.float64)
