"""Stable-Baselines3's ``VecEnv`` over psvs_sim's vector env (:mod:`psvs_sim.envs.vector`): what
``psvs-sim train --envs N`` steps.

SB3 resets an env in the step that ends its episode, the last observation kept in that env's
info as ``terminal_observation`` (and ``TimeLimit.truncated`` in every info), as its
``DummyVecEnv`` and ``SubprocVecEnv`` do; psvs_sim's vector env resets in the next step
(Gymnasium's ``AutoresetMode.NEXT_STEP``), so a step that ends some episodes is followed at
once by a reset of those envs alone. Observations, rewards, dones and infos are
``DummyVecEnv``'s, bitwise (``tests/training/test_sb3_vec_env.py``).
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from psvs_sim.envs.vector import PSVSVectorEnv
from psvs_sim.errors import InvalidInputError


class PSVSVecEnv(VecEnv):
    """``num_envs`` envs made by ``make()`` (picklable): a block per core, the first in this process,
    the others in ``workers`` worker processes (default cores - 1; :class:`PSVSVectorEnv`)."""

    def __init__(self, make, num_envs: int, workers: int | None = None):
        self.envs = PSVSVectorEnv(make, num_envs, workers=workers)
        self._actions = None
        super().__init__(num_envs, self.envs.single_observation_space, self.envs.single_action_space)

    def reset(self):
        options = [o or None for o in self._options]
        if any(o != options[0] for o in options):
            raise InvalidInputError("the vector env resets its envs with one set of options, got different ones per env")
        obs, self.reset_infos = self.envs.reset_each(seed=list(self._seeds), options=options[0])
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, infos = self.envs.step_each(self._actions)
        dones = terminated | truncated
        for i, info in enumerate(infos):
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if dones.any():
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = obs[i].copy()
            first, reset_infos = self.envs.reset_each(options={"reset_mask": dones})
            obs[dones] = first[dones]
            for i in np.flatnonzero(dones):
                self.reset_infos[i] = reset_infos[i]
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.envs.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        values = self.envs.apply(_get_attr, self._per_env(indices, (attr_name,)))
        return [values[i] for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        self.envs.apply(_set_attr, self._per_env(indices, (attr_name, value)))

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        results = self.envs.apply(_call_method, self._per_env(indices, (method_name, method_args, method_kwargs)))
        return [results[i] for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        results = self.envs.apply(is_wrapped, self._per_env(indices, (wrapper_class,)))
        return [results[i] for i in self._get_indices(indices)]

    def _per_env(self, indices, args: tuple) -> list:
        chosen = set(self._get_indices(indices))
        return [args if i in chosen else None for i in range(self.num_envs)]


def _get_attr(env, name: str):
    return env.get_wrapper_attr(name)


def _set_attr(env, name: str, value) -> None:
    env.set_wrapper_attr(name, value)


def _call_method(env, name: str, args, kwargs):
    return env.get_wrapper_attr(name)(*args, **kwargs)
