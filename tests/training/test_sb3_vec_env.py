"""The vector env of ``psvs-sim train --envs N`` against Stable-Baselines3's DummyVecEnv, the
reference it must equal bitwise: observations, rewards, dones, infos (``terminal_observation``
and ``TimeLimit.truncated`` included) and reset infos, over episodes that end; and the
attribute and method calls SB3 makes."""

from functools import partial

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from psvs_sim.training.sb3_vec_env import PSVSVecEnv  # noqa: E402

SHORT = partial(gym.make, "psvs_sim/Servo-v1", max_episode_steps=6)


def assert_same(got, want):
    if isinstance(want, dict):
        assert list(got) == list(want)
        for key in want:
            assert_same(got[key], want[key])
    elif isinstance(want, np.ndarray):
        assert got.dtype == want.dtype and np.array_equal(got, want)
    else:
        assert type(got) is type(want) and got == want


def test_the_train_vector_env_equals_sb3s_dummy_vec_env():
    ours, reference = PSVSVecEnv(SHORT, 3, workers=2), DummyVecEnv([SHORT] * 3)
    try:
        for env in (ours, reference):
            env.seed(7)
        assert_same(ours.reset(), reference.reset())
        assert_same(ours.reset_infos, reference.reset_infos)
        rng = np.random.default_rng(1)
        ended = 0
        for _ in range(14):  # two episodes of 6 steps per env, reset in the step that ends them
            a = rng.uniform(-1, 1, (3, 6)).astype(np.float32)
            got, want = ours.step(a), reference.step(a)
            for g, w in zip(got, want):
                assert_same(g, w) if not isinstance(w, list) else [assert_same(x, y) for x, y in zip(g, w)]
            assert_same(ours.reset_infos, reference.reset_infos)
            ended += int(want[2].sum())
        assert ended == 6
        assert ours.get_attr("action_mode") == reference.get_attr("action_mode") == ["twist"] * 3
        ours.set_attr("operator_note", "b", indices=[1])
        assert ours.get_attr("operator_note", indices=1) == ["b"]
        assert ours.env_method("get_wrapper_attr", "operator_note", indices=[1]) == ["b"]
        assert ours.env_is_wrapped(gym.wrappers.TimeLimit) == reference.env_is_wrapped(gym.wrappers.TimeLimit) == [True] * 3
    finally:
        ours.close()
        reference.close()
