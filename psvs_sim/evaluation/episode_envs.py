"""The Servo-v1 envs the episodes of this process run on, one per scenario, observation and
action mode and step limit, kept between episodes (:class:`~psvs_sim.envs.cache.EnvCache`)."""

from __future__ import annotations

import gymnasium as gym

from psvs_sim.envs.cache import EnvCache

ENV_ID = "psvs_sim/Servo-v1"
#: Envs kept per process (one per scenario and observation mode, most recently used first).
ENV_CACHE_SIZE = 4
_envs = EnvCache(ENV_CACHE_SIZE)


def episode_env(scenario, obs_mode: str, action_mode: str, max_episode_steps: int):
    """The Servo-v1 env of an episode, from this process's kept ones if it has it."""

    def make():
        env = gym.make(ENV_ID, scenario=scenario, obs_mode=obs_mode, action_mode=action_mode,
                       max_episode_steps=max_episode_steps)
        # the loop's per-physics-step peaks of |qd| / v_lim and |qdd| / a_lim (off in the env for speed)
        env.unwrapped.session.loop.track_peaks = True
        return env

    return _envs.get((repr(scenario.to_dict()), obs_mode, action_mode, max_episode_steps), make)


def close_envs() -> None:
    """Close this process's kept envs."""
    _envs.close()
