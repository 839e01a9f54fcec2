"""Lockstep through a real server: the same episode as in-process Servo-v1, Gymnasium's
checks, one client at a time."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import Raw, address, connect
from gymnasium.utils.env_checker import check_env

import psvs_sim  # noqa: F401  (registers the envs)
from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.remote import Client, RemoteError

FIGURES = ("true_position_error_mm", "true_orientation_error_deg", "sim_time_s", "reward_position")


def _pbvs_episode(env, seed):
    policy = PBVSPolicy.for_env(env)
    obs, info = env.reset(seed=seed)
    observations, total = [obs], 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        total += reward
        if terminated or truncated:
            return np.array(observations), total, info


def test_pbvs_through_the_server_is_the_in_process_run(lockstep_server):
    remote = gym.make("psvs_sim/Remote-v1", address=address(lockstep_server), timeout_s=300)
    local = gym.make("psvs_sim/Servo-v1", scenario="paradigm1")
    try:
        obs_r, total_r, info_r = _pbvs_episode(remote, seed=3)
        obs_l, total_l, info_l = _pbvs_episode(local, seed=3)
    finally:
        remote.close()
        local.close()
    assert info_l["is_success"] and info_r["is_success"]
    assert obs_r.shape == obs_l.shape  # same number of steps
    np.testing.assert_array_equal(obs_r, obs_l)  # every observation, bit for bit
    assert total_r == total_l
    for key in FIGURES:
        assert f"{info_r[key]:.3f}" == f"{info_l[key]:.3f}" and info_r[key] == info_l[key], key
    closed = remote.unwrapped.closed_reply
    assert closed["timing"]["cycles"] == len(obs_r) - 1
    assert closed["arm"]["at_rest"] and closed["arm"]["within_limits"]


def test_remote_env_passes_gymnasiums_checks(lockstep_server):
    env = gym.make("psvs_sim/Remote-v1", address=address(lockstep_server), timeout_s=300)
    try:
        # the close check makes a second env while this one is connected: a server serves one
        # client at a time (test_a_second_client_gets_busy), so closing twice is checked here
        check_env(env.unwrapped, skip_render_check=True, skip_close_check=True)
        obs, _ = env.reset(seed=1)
        assert env.observation_space.contains(obs)
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    finally:
        env.close()
    env.close()


def test_features_observation_matches_servo_v1(lockstep_server):
    remote = gym.make("psvs_sim/Remote-v1", address=address(lockstep_server), timeout_s=300, obs_mode="features")
    local = gym.make("psvs_sim/Servo-v1", scenario="paradigm1", obs_mode="features")
    try:
        a = np.array([0.5, -0.2, 0.1, 0.0, 0.3, -0.1], dtype=np.float32)
        np.testing.assert_array_equal(remote.reset(seed=5)[0], local.reset(seed=5)[0])
        for _ in range(5):
            np.testing.assert_array_equal(remote.step(a)[0], local.step(a)[0])
    finally:
        remote.close()
        local.close()


def test_a_nonfinite_action_brakes_as_in_servo_v1(lockstep_server):
    env = gym.make("psvs_sim/Remote-v1", address=address(lockstep_server), timeout_s=300)
    try:
        env.reset(seed=0)
        for _ in range(10):
            env.step(np.ones(6, dtype=np.float32))
        obs, _, _, _, info = env.step(np.full(6, np.nan))
        assert info["action_nonfinite"]
        speeds = [np.abs(env.step(np.full(6, np.nan))[0][14:20]).max() for _ in range(60)]
        assert speeds[-1] < 1e-3 < speeds[0]
    finally:
        env.close()


def test_a_second_client_gets_busy(lockstep_server):
    first = connect(lockstep_server)
    try:
        with pytest.raises(RemoteError) as err:
            Client(address(lockstep_server))
        assert err.value.code == "busy"
        first.reset(seed=0)  # the first one is still served
    finally:
        first.close()
    Client(address(lockstep_server)).close()  # and after it, the next one


def test_act_must_answer_the_current_cycle(lockstep_server):
    raw = Raw(lockstep_server)
    try:
        assert raw.hello()["type"] == "hello"
        assert raw.request({"type": "act", "cycle": 0, "action": [0] * 6})["code"] == "out_of_order"
        obs = raw.request({"type": "reset", "seed": 0})
        assert obs["type"] == "observation" and obs["cycle"] == 0
        reply = raw.request({"type": "act", "cycle": 4, "action": [0] * 6})
        assert (reply["code"], reply["field"]) == ("out_of_order", "cycle")
        assert raw.request({"type": "act", "cycle": 0, "action": [0] * 6})["cycle"] == 1
    finally:
        raw.close()
