"""The env a learner trains on: its observation scaling against the observation tables of
Servo-v1 (psvs_sim/envs/servo.py), its residual PBVS against PBVS stepping the env itself,
and RLlib's env creator against the same env built directly. No optional extra needed."""

import gymnasium as gym
import numpy as np
import pytest

import psvs_sim  # noqa: F401  (registers the envs)
from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.errors import InvalidInputError
from psvs_sim.training.env import TrainingEnv
from psvs_sim.training.observation import ScaledObservation
from psvs_sim.training.rllib import make_env, training_env


def _raw_and_scaled(obs_mode: str, seed: int = 3):
    raw_env = gym.make("psvs_sim/Servo-v1", obs_mode=obs_mode)
    scaled_env = TrainingEnv(obs_mode=obs_mode).make()
    raw, _ = raw_env.reset(seed=seed)
    scaled, _ = scaled_env.reset(seed=seed)
    return raw_env, scaled_env, raw, scaled


def test_pose_scaling_follows_the_observation_table():
    raw_env, scaled_env, raw, x = _raw_and_scaled("pose")
    space = raw_env.observation_space
    assert isinstance(scaled_env, ScaledObservation) and x.dtype == np.float32
    # 0-5: the PBVS error over 50 mm / 0.05 rad, not centred
    np.testing.assert_allclose(x[:6], raw[:6] / 0.05, rtol=1e-6)
    # 6: the tracked flag in [0, 1] -> [-1, 1]; 7: the frame age over 0.1 s
    assert x[6] == pytest.approx(2 * raw[6] - 1) and x[6] == 1.0
    assert x[7] == pytest.approx(raw[7] / 0.1, rel=1e-6)
    # 8-19: joint angles and velocities, their limits mapped to -1 and +1
    lo, hi = space.low[8:], space.high[8:]
    np.testing.assert_allclose(x[8:], (raw[8:] - (hi + lo) / 2) / ((hi - lo) / 2), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(scaled_env.observation_space.low[8:], -1.0, atol=1e-6)
    np.testing.assert_allclose(scaled_env.observation_space.high[8:], 1.0, atol=1e-6)


def test_feature_scaling_maps_the_sensor_to_the_unit_box():
    raw_env, _, raw, x = _raw_and_scaled("features")
    w, h = raw_env.unwrapped._world.config.width_px, raw_env.unwrapped._world.config.height_px
    u, v = raw[0:12:2], raw[1:12:2]
    np.testing.assert_allclose(x[0:12:2], (u - (w - 1) / 2) / (w / 2), rtol=1e-6)
    np.testing.assert_allclose(x[1:12:2], (v - (h - 1) / 2) / (h / 2), rtol=1e-6)
    np.testing.assert_array_equal(x[12:], 2 * raw[12:] - 1)
    assert np.all(np.abs(x) <= 1.0)


def test_images_are_left_to_the_cnn():
    env = TrainingEnv(obs_mode="image", image_size_px=(32, 24)).make()
    assert not isinstance(env, ScaledObservation)
    assert env.observation_space.shape == (24, 32, 1) and env.observation_space.dtype == np.uint8


def test_a_zero_residual_is_pbvs_step_for_step():
    """The residual env stepped with zeros and the plain env stepped by PBVS itself: the
    same true errors at every step, and the residual's info names PBVS's action."""
    residual = TrainingEnv(obs_mode="pose", residual_gain=1.5).make()
    plain = gym.make("psvs_sim/Servo-v1", obs_mode="pose")
    pbvs = PBVSPolicy.for_env(plain, 1.5)
    residual.reset(seed=11)
    obs, _ = plain.reset(seed=11)
    errors = []
    for _ in range(40):
        action = pbvs(obs)
        obs, r_plain, *_, info_plain = plain.step(action)
        _, r_res, *_, info_res = residual.step(np.zeros(6, dtype=np.float32))
        np.testing.assert_array_equal(info_res["pbvs_action"], action)
        assert info_res["true_position_error_mm"] == info_plain["true_position_error_mm"]
        assert r_res == r_plain
        errors.append(info_plain["true_position_error_mm"])
    # PBVS closes the error, at most at the twist's top speed (0.05 m/s) over the 39 cycles of 28 ms
    assert 10.0 < errors[0] - errors[-1] <= 1e3 * 0.05 * 39 * 0.028


@pytest.mark.parametrize("kwargs, message", [
    ({"task": "juggle"}, r"--task must be one of \['servo', 'track'\], got 'juggle'"),
    ({"obs_mode": "state"}, r"--obs must be one of"),
    ({"obs_mode": "features", "residual_gain": 1.0}, r"needs --obs pose, not 'features'"),
    ({"residual_gain": 0.0}, r"PBVS gain must be > 0, got 0.0"),
])
def test_bad_training_envs_are_named(kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        TrainingEnv(**kwargs)


def test_rllib_creator_builds_the_training_env():
    config = {"obs_mode": "pose", "residual_gain": 1.0, "scenario": "dropout20"}
    assert training_env(config) == TrainingEnv("servo", "pose", "dropout20", 1.0)
    a, b = make_env(config), TrainingEnv("servo", "pose", "dropout20", 1.0).make()
    np.testing.assert_array_equal(a.reset(seed=5)[0], b.reset(seed=5)[0])
    assert a.unwrapped.scenario.name == "dropout20"
    with pytest.raises(InvalidInputError, match=r"unknown key 'obs'; the keys are \['task', 'obs_mode'"):
        make_env({"obs": "pose"})
