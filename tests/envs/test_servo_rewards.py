"""Servo-v1, Track-v1 and Replay-v1 rewards against an independent computation from the simulated poses,
the terms summing to the reward, the lost-target penalty, and the drive-away exploit it closes."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import psvs_sim  # noqa: F401  (registers the envs)
from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.envs.replay import ReplayPolicy

TERMS = ("reward_position", "reward_orientation", "reward_effort", "reward_success", "reward_lost")


def _true_errors(env):
    """Camera-to-goal distance (m) and rotation (rad) from MuJoCo's poses, by SciPy, not the package."""
    base = env.unwrapped
    w, s = base._world, base.session
    T_world_cam = w.T_world_flange() @ s.true_config.T_flange_cam
    T_world_cam_goal = w.T_world_tob @ np.linalg.inv(s.T_cam_tob_desired)
    pos = np.linalg.norm(T_world_cam[:3, 3] - T_world_cam_goal[:3, 3])
    rot = Rotation.from_matrix(T_world_cam_goal[:3, :3].T @ T_world_cam[:3, :3]).magnitude()
    return pos, rot


@pytest.mark.parametrize("env_id", ["psvs_sim/Servo-v1", "psvs_sim/Track-v1"])
def test_reward_terms_are_the_true_errors_and_sum_to_the_reward(env_id):
    env = gym.make(env_id)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(12):
        a = rng.uniform(-1.5, 1.5, 6).astype(np.float32)
        _, r, term, trunc, info = env.step(a)
        pos, rot = _true_errors(env)
        assert info["reward_position"] == pytest.approx(-pos / 0.1, rel=1e-9, abs=1e-12)
        assert info["reward_orientation"] == pytest.approx(-rot / 0.5, rel=1e-7, abs=1e-9)
        a_used = np.clip(a.astype(np.float64), -1, 1)
        assert info["reward_effort"] == pytest.approx(-0.01 * float(a_used @ a_used), rel=1e-12)
        assert r == pytest.approx(sum(info[k] for k in TERMS), rel=1e-12, abs=1e-12)
        assert info["reward_position"] <= 0 and info["reward_orientation"] <= 0
    env.close()


def test_reward_weights_scale_their_terms():
    env = gym.make("psvs_sim/Servo-v1", position_weight=2.0, orientation_weight=0.0, effort_weight=1.0)
    env.reset(seed=1)
    _, r, *_, info = env.step(np.full(6, 0.5, dtype=np.float32))
    pos, _ = _true_errors(env)
    assert info["reward_position"] == pytest.approx(-2 * pos / 0.1) and info["reward_orientation"] == 0.0
    assert info["reward_effort"] == pytest.approx(-1.5)
    env.close()


def test_state_observation_at_reset_is_the_new_episodes_truth():
    env = gym.make("psvs_sim/Servo-v1", obs_mode="state")
    for seed in (3, 4):  # a new env, then a second episode: never the previous episode's error
        obs, info = env.reset(seed=seed)
        pos, rot = _true_errors(env)
        assert np.linalg.norm(obs[:3]) == pytest.approx(pos, rel=1e-9)
        assert np.linalg.norm(obs[3:6]) == pytest.approx(rot, rel=1e-7)
        assert info["true_position_error_mm"] == pytest.approx(pos * 1e3, rel=1e-9)
    env.close()


def _episode(env, seed, policy):
    obs, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        total, steps = total + r, steps + 1
        if term or trunc:
            return total, steps, info


def test_losing_the_target_costs_the_remaining_steps_at_the_start_error():
    env = gym.make("psvs_sim/Servo-v1")
    _, info0 = env.reset(seed=2)
    start_cost = -(info0["reward_position"] + info0["reward_orientation"])
    away = np.array([0.0, 0.0, -1.0, 1.0, 0.0, 0.0], dtype=np.float32)
    total, steps, info = _episode(env, 2, lambda obs: away)
    assert info["lost"] and not info["is_success"] and steps < 500
    assert info["reward_lost"] == pytest.approx(-start_cost * (500 - steps), rel=1e-12)
    env.close()


def test_driving_away_scores_below_pbvs_at_every_gain_that_succeeds():
    """The exploit of Servo-v0 (a constant drive-away action beat PBVS): over 20 seeds, it now scores
    below PBVSPolicy at every gain from 0.25 to 4 whose episodes succeed."""
    env = gym.make("psvs_sim/Servo-v1")
    seeds = range(20)
    away = np.array([0.0, 0.0, -1.0, 1.0, 0.0, 0.0], dtype=np.float32)
    drive_away = np.mean([_episode(env, s, lambda obs: away)[0] for s in seeds])
    succeeded = 0
    for gain in (0.25, 0.5, 1.0, 2.0, 4.0):
        policy = PBVSPolicy.for_env(env, gain=gain)
        runs = [_episode(env, s, policy) for s in seeds]
        if all(info["is_success"] for *_, info in runs):
            succeeded += 1
            assert np.mean([total for total, *_ in runs]) > drive_away, gain
    assert succeeded >= 3
    env.close()


@pytest.mark.parametrize("perturbation", [0.0, pytest.param(0.3, marks=pytest.mark.slow)])
def test_replay_reward_terms_are_the_true_tool_errors_and_sum_to_the_reward(perturbation):
    """Replay-v1: the tool's pose from MuJoCo's flange (world frame = base frame) against the
    plan's reference at the step's path index, by SciPy, at every step; the terms sum to the
    reward; the success bonus is paid on the completing step only, and only when every error
    stayed below 2 mm (ReplayPolicy alone: 1.44 mm; its first 12 actions perturbed by
    +-0.3: 8.6 mm)."""
    env = gym.make("psvs_sim/Replay-v1", max_episode_steps=2600)
    base = env.unwrapped
    obs, info = env.reset(seed=0)
    policy = ReplayPolicy(env)
    rng = np.random.default_rng(0)
    worst, step = 0.0, 0
    while True:
        a = policy(obs)
        if step < 12:
            a = np.clip(a + rng.uniform(-perturbation, perturbation, 6), -1.5, 1.5).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        step += 1
        T_tool = base._world.T_world_flange() @ base.plan.T_flange_tool
        T_ref = base.plan.tool_targets[info["path_index"]]
        pos = np.linalg.norm(T_tool[:3, 3] - T_ref[:3, 3])
        rot = Rotation.from_matrix(T_ref[:3, :3].T @ T_tool[:3, :3]).magnitude()
        worst = max(worst, pos)
        # MuJoCo's flange against the env's Pinocchio one: measured at most 3.6e-11 relative in
        # the position term and 1.7e-14 absolute in the orientation term over both episodes
        assert info["reward_position"] == pytest.approx(-pos / 0.01, rel=1e-10)
        assert info["reward_orientation"] == pytest.approx(-rot / 0.05, rel=0, abs=5e-14)
        a_used = np.clip(a.astype(np.float64), -1, 1)
        assert info["reward_effort"] == pytest.approx(-0.01 * float(a_used @ a_used), rel=1e-12)
        assert r == pytest.approx(sum(info[k] for k in TERMS[:4]), rel=1e-12, abs=1e-12)
        if term or trunc:
            break
        assert info["reward_success"] == 0.0
    assert term and info["path_index"] == len(base.plan.tool_targets) - 1
    assert info["is_success"] == (perturbation == 0.0) == (worst < 2e-3)
    assert info["reward_success"] == (10.0 if perturbation == 0.0 else 0.0)
    env.close()
