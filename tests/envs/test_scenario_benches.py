"""PBVS on harder scenarios over many seeds (slow): the figures the README reports."""

import gymnasium as gym
import numpy as np
import pytest

import psvs_sim


def _success_and_times(scenario, seeds, **fields):
    env = gym.make("psvs_sim/Servo-v1", scenario=scenario, **fields)
    policy = psvs_sim.PBVSPolicy.for_env(env)
    ok, times = [], []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        while True:
            obs, r, term, trunc, info = env.step(policy(obs))
            if term or trunc:
                break
        ok.append(info["is_success"])
        if info["is_success"]:
            times.append(info["sim_time_s"])
    env.close()
    return np.array(ok), np.array(times)


@pytest.mark.slow
def test_pbvs_on_the_puma560_with_b120_latency_100ms_and_10pct_dropout():
    ok, times = _success_and_times("puma560_b120_latency100_dropout10", range(100, 150))
    print(f"\npuma560, b = 120 mm, 100 ms latency, 10 % dropout: success {ok.mean():.2f} over {ok.size} seeds; "
          f"convergence time median {np.median(times):.2f} s, p90 {np.percentile(times, 90):.2f} s")
    assert ok.mean() >= 0.95
