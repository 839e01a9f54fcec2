"""Servo-v1 batched for training: env-steps per second of ``gymnasium.make_vec`` against one env.

* ``vector_single_env_steps_per_s``: one ``psvs_sim/Servo-v1`` (pose mode, zero actions),
  env-steps per wall second.
* ``vector_native{N}_env_steps_per_s``: ``gym.make_vec("psvs_sim/Servo-v1", num_envs=N)``,
  psvs_sim's own vector env (:mod:`psvs_sim.envs.vector`: a block of envs per core), with
  N = C, 2 C and 4 C envs, C the cores this process may use (at least 2); ``vector_async{C}_...`` and
  ``vector_sync{C}_...`` Gymnasium's ``AsyncVectorEnv`` (a process per env) and
  ``SyncVectorEnv`` (all in this process) of C envs: env-steps (N per vector step) per wall
  second.
* ``..._speedup``: those rates over one env's. Every vector block lies between two blocks of
  the one env (one env, a vector env, one env, the next vector env, ...), and the speedup is
  the median over the rounds of its rate over the mean of those two: the pair is a fraction
  of a second apart, so that the load of a shared machine (and a virtual machine's
  phases of slower cores) weighs on both sides alike.
* ``vector_free{C}_...``: C processes stepping an env each with nothing between them (no
  vector env), their combined env-steps per second over a block that all run: the most a
  vector env of C envs could reach on this machine then. On a virtual machine whose cores
  run at different speeds at different times, this ceiling can lie well below C times one
  env's rate (a vector step waits for its slowest block).
* ``vector_native{N}_of_free``: the native vector env's rate over that ceiling, median of the
  rounds' ratios (measured one block apart): the share the vector env itself keeps.
* ``vector_cpu_count``: C.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from functools import partial

import gymnasium as gym
import numpy as np

from psvs_sim.envs.vector import usable_cores

ENV_ID = "psvs_sim/Servo-v1"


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


def _free_runner(steps: int, go, done) -> None:
    """A process stepping its own env, ``steps`` steps per request on ``go`` (None ends it),
    answering with the block's start and end (``time.monotonic``, one clock for all processes)."""
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    _single_block(env, steps)  # untimed: first-use costs
    done.put(None)
    while go.get() is not None:
        t0 = time.monotonic()
        _single_block(env, steps)
        done.put((t0, time.monotonic()))
    env.close()


class _FreeRunners:
    """``n`` processes with an env each and nothing between them: their combined env-steps per
    second over a block that all of them run is the most that any vector env of ``n``
    envs, one per process, could reach on this machine at that time."""

    def __init__(self, n: int, steps: int):
        ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
        self.steps, self.go, self.done = steps, [ctx.Queue() for _ in range(n)], ctx.Queue()
        self.processes = [ctx.Process(target=_free_runner, args=(steps, go, self.done), daemon=True) for go in self.go]
        for p in self.processes:
            p.start()
        for _ in self.processes:
            self.done.get(timeout=300.0)

    def block(self) -> float:
        for go in self.go:
            go.put(self.steps)
        spans = [self.done.get(timeout=300.0) for _ in self.go]
        return len(spans) * self.steps / (max(t1 for _, t1 in spans) - min(t0 for t0, _ in spans))

    def close(self) -> None:
        for go in self.go:
            go.put(None)
        for p in self.processes:
            p.join(timeout=10.0)
            if p.is_alive():
                p.terminate()


def run(quick: bool) -> dict:
    steps, rounds = (100, 3) if quick else (200, 15)
    c = max(2, usable_cores())
    layouts = {f"native{c}": (c, None), f"native{2 * c}": (2 * c, None), f"native{4 * c}": (4 * c, None),
               f"async{c}": (c, "async"), f"sync{c}": (c, "sync")}
    single = gym.make(ENV_ID)
    single.reset(seed=0)
    vectors, free = {}, None
    try:
        for name, (n, mode) in layouts.items():
            vectors[name] = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode=mode)
            vectors[name].reset(seed=0)
            _vector_block(vectors[name], steps)  # untimed: the workers' first steps
        free = _FreeRunners(c, steps)
        blocks = {name: partial(_vector_block, envs, steps) for name, envs in vectors.items()}
        blocks[f"free{c}"] = free.block
        before = _single_block(single, steps)
        singles, rates, ratios = [before], {name: [] for name in blocks}, {name: [] for name in blocks}
        for _ in range(rounds):
            for name, block in blocks.items():
                rate = block()
                after = _single_block(single, steps)
                rates[name].append(rate)
                ratios[name].append(rate / (0.5 * (before + after)))
                singles.append(after)
                before = after
    finally:
        single.close()
        for envs in vectors.values():
            envs.close()
        if free is not None:
            free.close()
    out = {"vector_single_env_steps_per_s": float(np.median(singles)), "vector_cpu_count": usable_cores()}
    for name in blocks:
        out[f"vector_{name}_env_steps_per_s"] = float(np.median(rates[name]))
        out[f"vector_{name}_speedup"] = float(np.median(ratios[name]))
    for name in layouts:
        if name.startswith("native"):
            out[f"vector_{name}_of_free"] = float(np.median(np.array(rates[name]) / np.array(rates[f"free{c}"])))
    return out
