import numpy as np
import pytest

from psvs_sim.control.ibvs import IBVSGoal, ibvs_twist
from psvs_sim.control.policy import IBVSPolicy
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, rot_z, transform_points
from psvs_sim.optics import PSVSConfig, project_pinhole
from psvs_sim.targets import LedTarget

CONFIG = PSVSConfig()
LEDS = LedTarget().led_positions()
DESIRED = make_pose(t=[0.0, 0.0, 0.55])
SCALE = np.array([0.05] * 3 + [0.05] * 3)


def features_obs(T_cam_tob, hide=None):
    """The Servo env's 18-value features observation: 12 pixels (left LEDs 0-2, right), 6 flags."""
    uv = project_pinhole(CONFIG, transform_points(T_cam_tob, LEDS)).uv.reshape(6, 2)
    valid = np.ones(6)
    if hide is not None:
        uv[hide], valid[hide] = 0.0, 0.0
    return np.concatenate([uv.ravel(), valid])


def test_policy_is_the_ibvs_twist_scaled_to_the_action_space():
    T = make_pose(rot_z(0.01), [0.002, -0.001, 0.56])
    policy = IBVSPolicy(CONFIG, LEDS, DESIRED, gain=0.7, interaction="mean", twist_scale=SCALE)
    uv = project_pinhole(CONFIG, transform_points(T, LEDS)).uv
    expect = ibvs_twist(CONFIG, uv, IBVSGoal.at_pose(CONFIG, LEDS, DESIRED), 0.7, "mean")
    np.testing.assert_allclose(policy(features_obs(T)) * SCALE, expect, rtol=1e-6, atol=1e-9)
    # the camera 4 mm to the right of its goal (the TOB seen 4 mm to the left): the analytic
    # twist -lambda d (tests/control/test_ibvs.py), here -0.7 * 4 mm / 50 mm/s of action
    a = policy(features_obs(make_pose(t=[-0.004, 0.0, 0.55])))
    np.testing.assert_allclose(a, [-0.7 * 0.004 / 0.05, 0, 0, 0, 0, 0], atol=1e-6)


def test_large_errors_saturate_with_the_direction_kept():
    T = make_pose(rot_z(0.3), [0.03, -0.02, 0.7])
    policy = IBVSPolicy(CONFIG, LEDS, DESIRED, gain=1.0, twist_scale=SCALE)
    a = policy(features_obs(T))
    twist = ibvs_twist(CONFIG, project_pinhole(CONFIG, transform_points(T, LEDS)).uv, policy.goal, 1.0)
    assert np.max(np.abs(a)) == pytest.approx(1.0)
    np.testing.assert_allclose(a / np.linalg.norm(a), (twist / SCALE) / np.linalg.norm(twist / SCALE), atol=1e-6)


def test_brakes_unless_all_six_features_are_valid_and_batches_work():
    policy = IBVSPolicy(CONFIG, LEDS, DESIRED, twist_scale=SCALE)
    T = make_pose(t=[0.0, 0.0, 0.6])
    for hidden in range(6):
        np.testing.assert_array_equal(policy(features_obs(T, hide=hidden)), 0.0)
    out = policy(np.stack([features_obs(T), features_obs(T, hide=2)]))
    assert out.shape == (2, 6) and np.all(out[1] == 0) and out[0, 2] > 0  # advance toward the TOB
    with pytest.raises(InvalidInputError, match="features"):
        policy(np.zeros(20))
    with pytest.raises(InvalidInputError, match="interaction"):
        IBVSPolicy(CONFIG, LEDS, DESIRED, interaction="middle")


def test_brakes_on_pixels_that_cannot_be_a_target_in_front():
    policy = IBVSPolicy(CONFIG, LEDS, DESIRED, twist_scale=SCALE)
    obs = features_obs(make_pose(t=[0.003, 0.0, 0.6]))
    assert np.any(policy(obs) != 0)
    for led in range(3):
        # a non-finite pixel, flagged valid
        bad = obs.copy()
        bad[2 * led + 1] = np.nan
        np.testing.assert_array_equal(policy(bad), 0.0)
        # no disparity, or a negative one: the right view's u at or past the left view's
        for shift in (0.0, 5.0):
            bad = obs.copy()
            bad[6 + 2 * led] = bad[2 * led] + shift
            np.testing.assert_array_equal(policy(bad), 0.0)
    # validity flags are 0 or 1: half-valid is not valid
    half = obs.copy()
    half[12:] = 0.5
    np.testing.assert_array_equal(policy(half), 0.0)


def test_needs_the_three_leds_of_the_tob():
    four = np.vstack([LEDS, LEDS.mean(axis=0)])
    with pytest.raises(InvalidInputError, match="three LEDs"):
        IBVSPolicy(CONFIG, four, DESIRED)
    with pytest.raises(InvalidInputError, match="twist_scale"):
        IBVSPolicy(CONFIG, LEDS, DESIRED, twist_scale=(0.05, -0.05, 0.05, 0.05, 0.05, 0.05))


def test_defaults_and_observation_shapes():
    import gymnasium as gym

    policy = IBVSPolicy(CONFIG, LEDS, DESIRED)
    env = gym.make("psvs_sim/Servo-v1", obs_mode="features")
    assert policy.gain == 1.0 and policy.interaction == "current"
    np.testing.assert_array_equal(policy.twist_scale, env.unwrapped.twist_scale)
    env.close()
    for bad in (np.zeros(12), np.zeros(20), np.zeros(()), np.zeros((2, 3, 18))):
        with pytest.raises(InvalidInputError, match="features"):
            policy(bad)
    with pytest.raises(InvalidInputError, match="three LEDs of the TOB, got 2"):
        IBVSPolicy(CONFIG, LEDS[:2], DESIRED)
    with pytest.raises(InvalidInputError, match="three LEDs of the TOB, got 4"):
        IBVSPolicy(CONFIG, np.vstack([LEDS, LEDS.mean(axis=0)]), DESIRED)


def test_each_validity_flag_counts_even_with_its_pixel_in_place():
    policy = IBVSPolicy(CONFIG, LEDS, DESIRED, twist_scale=SCALE)
    obs = features_obs(make_pose(t=[0.003, 0.0, 0.6]))
    for k in range(6):
        bad = obs.copy()
        bad[12 + k] = 0.0  # flagged invalid, the pixel left as it was
        np.testing.assert_array_equal(policy(bad), 0.0)


def test_an_led_on_the_top_pixel_row_is_a_valid_feature():
    # The TOB 65.5 mm up: LED 2 at v = 0.3 px in both views, inside the image. Pixels are not
    # flags: the policy servos toward the goal (its y twist saturated), it does not brake.
    T = make_pose(t=[0.0, (0.3 - 164.38) / 2504, 0.6])
    obs = features_obs(T)
    assert obs[11] == pytest.approx(0.3, abs=1e-6) and project_pinhole(CONFIG, transform_points(T, LEDS)).visible.all()
    a = IBVSPolicy(CONFIG, LEDS, DESIRED, twist_scale=SCALE)(obs)
    assert a[1] == pytest.approx(-1.0) and a[2] > 0
