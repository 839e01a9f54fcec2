"""Ray RLlib: the training env for RLlib's workers.

Gymnasium's registry lives in one process and does not reach Ray's workers, so RLlib
builds its envs through a creator registered with ``ray.tune.register_env``: :func:`register`
registers :func:`make_env` under :data:`ENV_NAME`, and an algorithm's ``env_config`` holds
the fields of :class:`~psvs_sim.training.env.TrainingEnv` (any left out take its defaults)::

    from ray.rllib.algorithms.ppo import PPOConfig
    from psvs_sim.training.rllib import register

    config = (PPOConfig()
              .environment(register(), env_config={"obs_mode": "pose", "scenario": "paradigm1_random"})
              .env_runners(num_env_runners=2))
    algo = config.build_algo()
    for _ in range(100):
        algo.train()

Every worker then runs the env ``psvs-sim train`` would train on (``gym.make`` with
Gymnasium's checks, the fixed observation scaling, the residual PBVS with
``residual_gain``). A scenario file must be readable at the same path on every node of a
cluster; a bundled scenario's name always is.
"""

from __future__ import annotations

from dataclasses import fields

import gymnasium as gym

from psvs_sim.errors import InvalidInputError
from psvs_sim.extras import import_extra
from psvs_sim.training.env import TrainingEnv

ENV_NAME = "psvs_sim_training_env"
_FIELDS = tuple(f.name for f in fields(TrainingEnv))


def training_env(env_config) -> TrainingEnv:
    """The :class:`TrainingEnv` an ``env_config`` (a dict, or RLlib's ``EnvContext``) names;
    an unknown key is an error naming it."""
    config = dict(env_config)
    unknown = sorted(set(config) - set(_FIELDS))
    if unknown:
        raise InvalidInputError(f"RLlib env_config: unknown key {unknown[0]!r}; the keys are {list(_FIELDS)}")
    if "image_size_px" in config:
        config["image_size_px"] = tuple(config["image_size_px"])
    return TrainingEnv(**config)


def make_env(env_config) -> gym.Env:
    """RLlib's env creator: the training env of ``env_config`` (module docstring)."""
    return training_env(env_config).make()


def register(name: str = ENV_NAME) -> str:
    """Register :func:`make_env` with Ray Tune's registry under ``name``; returns ``name``
    (to pass to ``AlgorithmConfig.environment``)."""
    import_extra("ray.tune.registry", "RLlib training", "Ray", "scale").register_env(name, make_env)
    return name
