import numpy as np
import pytest

from psvs_sim.control.pbvs import pbvs_error, pbvs_twist, saturate_twist
from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, rot_x, rot_z

DESIRED = make_pose(t=[0.0, 0.0, 0.55])
SCALE = np.array([0.05] * 3 + [0.05] * 3)


def pose_obs(T, tracked=1.0):
    e, _ = pbvs_error(T, DESIRED)
    return np.concatenate([e, [tracked, 0.0], np.zeros(12)])


def test_policy_is_the_pbvs_twist_scaled_to_the_action_space():
    T = make_pose(rot_z(0.01) @ rot_x(-0.005), [0.002, -0.001, 0.56])
    policy = PBVSPolicy(gain=1.0, twist_scale=SCALE)
    a = policy(pose_obs(T))
    np.testing.assert_allclose(a * SCALE, pbvs_twist(T, DESIRED, 1.0), rtol=1e-6, atol=1e-9)


def test_large_errors_saturate_with_the_direction_kept():
    T = make_pose(rot_z(0.5), [0.1, -0.05, 0.8])
    a = PBVSPolicy(gain=1.0, twist_scale=SCALE)(pose_obs(T))
    twist = pbvs_twist(T, DESIRED, 1.0)
    assert np.max(np.abs(a)) == pytest.approx(1.0)
    np.testing.assert_allclose(a / np.linalg.norm(a), (twist / SCALE) / np.linalg.norm(twist / SCALE), atol=1e-6)
    np.testing.assert_allclose(saturate_twist(twist, SCALE), a * SCALE, rtol=1e-6)


def test_untracked_target_gives_zero_action_and_batches_work():
    policy = PBVSPolicy(twist_scale=SCALE)
    T = make_pose(t=[0.0, 0.0, 0.6])
    np.testing.assert_array_equal(policy(pose_obs(T, tracked=0.0)), 0.0)
    batch = np.stack([pose_obs(T), pose_obs(T, 0.0)])
    out = policy(batch)
    assert out.shape == (2, 6) and np.all(out[1] == 0) and out[0, 2] > 0  # advance toward the TOB
    with pytest.raises(InvalidInputError, match="pose"):
        policy(np.zeros(3))


def test_bad_scales_and_observations_are_named_and_non_finite_errors_brake():
    with pytest.raises(InvalidInputError, match="twist_scale"):
        PBVSPolicy(twist_scale=(0.05, 0.05, 0.0, 0.05, 0.05, 0.05))
    policy = PBVSPolicy(twist_scale=SCALE)
    with pytest.raises(InvalidInputError, match="pose"):
        policy(np.zeros(6))  # no tracked flag
    assert policy(np.zeros(7)).shape == (6,)  # error and flag are all it reads
    obs = pose_obs(make_pose(t=[0.01, 0.0, 0.6]))
    assert np.any(policy(obs) != 0)
    for k in range(6):
        bad = obs.copy()
        bad[k] = np.nan
        np.testing.assert_array_equal(policy(bad), 0.0)


def test_for_env_takes_the_envs_twist_scale_and_needs_pose_and_twist():
    import gymnasium as gym

    env = gym.make("psvs_sim/Servo-v1", max_linear_speed=0.02, max_angular_speed=0.1)
    policy = PBVSPolicy.for_env(env, gain=0.6)
    np.testing.assert_array_equal(policy.twist_scale, [0.02] * 3 + [0.1] * 3)
    assert policy.gain == 0.6
    env.close()
    for kwargs in ({"obs_mode": "features"}, {"action_mode": "joint"}):
        env = gym.make("psvs_sim/Servo-v1", **kwargs)
        with pytest.raises(InvalidInputError, match="obs_mode='pose' and action_mode='twist'"):
            PBVSPolicy.for_env(env)
        env.close()


def test_defaults_are_gain_1_and_the_default_envs_twist_scale():
    import gymnasium as gym

    env = gym.make("psvs_sim/Servo-v1")
    for policy in (PBVSPolicy(), PBVSPolicy.for_env(env)):
        assert policy.gain == 1.0
        np.testing.assert_array_equal(policy.twist_scale, env.unwrapped.twist_scale)
    env.close()
    # modes built at run time (e.g. read from a file) are the same modes
    env = gym.make("psvs_sim/Servo-v1", obs_mode="".join(["po", "se"]), action_mode="".join(["tw", "ist"]))
    assert PBVSPolicy.for_env(env).gain == 1.0
    env.close()
    env = gym.make("psvs_sim/Servo-v1", obs_mode="state")
    with pytest.raises(InvalidInputError, match="obs_mode='pose'"):
        PBVSPolicy.for_env(env)
    env.close()


def test_observations_of_other_ranks_are_named():
    policy = PBVSPolicy(twist_scale=SCALE)
    for bad in (np.zeros(()), np.zeros((8, 2, 20))):
        with pytest.raises(InvalidInputError, match="pose"):
            policy(bad)
