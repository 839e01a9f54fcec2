"""Servo-v1 batched for training: env-steps per second of ``gymnasium.make_vec`` against one env.

* ``vector_single_env_steps_per_s``: one ``psvs_sim/Servo-v1`` (pose mode, zero actions),
  env-steps per wall second.
* ``vector_native{N}_env_steps_per_s``: ``gym.make_vec("psvs_sim/Servo-v1", num_envs=N)``,
  psvs_sim's own vector env (:mod:`psvs_sim.envs.vector`: a block of envs per core), with
  N = C, 2 C and 4 C envs, C the cores this process may use (at least 2); ``vector_async{C}_...`` and
  ``vector_sync{C}_...`` Gymnasium's ``AsyncVectorEnv`` (a process per env) and
  ``SyncVectorEnv`` (all in this process) of C envs: env-steps (N per vector step) per wall
  second.
* ``..._speedup``: those rates over one env's. The sides are measured interleaved (one env,
  each vector env, one env again ...) and each ratio is the median of the rounds' ratios, so
  that the load of a shared machine weighs on both sides alike.
* ``vector_cpu_count``: C.
"""

from __future__ import annotations

import os
import time

import gymnasium as gym
import numpy as np


ENV_ID = "psvs_sim/Servo-v1"


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _single_block(env, steps: int) -> float:
    """Env-steps per second of ``steps`` zero-action steps of one env."""
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def _vector_block(envs, steps: int) -> float:
    """Env-steps per second of ``steps`` env-steps of a vector env (it resets its own envs)."""
    zero = np.zeros(envs.action_space.shape, dtype=envs.action_space.dtype)
    n = envs.num_envs
    t0 = time.perf_counter()
    for _ in range(max(1, steps // n)):
        envs.step(zero)
    return n * max(1, steps // n) / (time.perf_counter() - t0)


def run(quick: bool) -> dict:
    steps, rounds = (200, 3) if quick else (400, 21)
    c = max(2, _cores())
    layouts = {f"native{c}": (c, None), f"native{2 * c}": (2 * c, None), f"native{4 * c}": (4 * c, None),
               f"async{c}": (c, "async"), f"sync{c}": (c, "sync")}
    single = gym.make(ENV_ID)
    single.reset(seed=0)
    vectors = {}
    try:
        for name, (n, mode) in layouts.items():
            vectors[name] = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode=mode)
            vectors[name].reset(seed=0)
            _vector_block(vectors[name], steps // 4)  # untimed: the workers' first steps
        _single_block(single, steps // 4)
        rates = {name: [] for name in ("single", *layouts)}
        for _ in range(rounds):
            rates["single"].append(_single_block(single, steps))
            for name, envs in vectors.items():
                rates[name].append(_vector_block(envs, steps))
    finally:
        single.close()
        for envs in vectors.values():
            envs.close()
    single_rate = np.array(rates["single"])
    out = {"vector_single_env_steps_per_s": float(np.median(single_rate)), "vector_cpu_count": _cores()}
    for name in layouts:
        r = np.array(rates[name])
        out[f"vector_{name}_env_steps_per_s"] = float(np.median(r))
        out[f"vector_{name}_speedup"] = float(np.median(r / single_rate))
    return out
