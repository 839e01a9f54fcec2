"""Servo-v1's episode rules and observations against their documented definitions, recomputed
from the info of each step and from the simulated state: success after the hold time inside
the tolerances, lost after the timeout untracked, the pose and features observation layouts."""

import math

import gymnasium as gym
import numpy as np
import pytest

import psvs_sim
from psvs_sim.geometry import invert_pose

ENV_ID = "psvs_sim/Servo-v1"
DT = 0.028  # paradigm 1's control period


def _run(env, policy, seed, steps, **reset):
    obs, info = env.reset(seed=seed, **reset)
    out = [(obs, info, 0.0, False)]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(policy(obs))
        out.append((obs, info, r, term))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("tol_mm, tol_deg", [(2.0, 0.8), (6.0, 0.1)])  # the second: the position is inside first
def test_success_comes_after_the_hold_time_inside_both_tolerances(tol_mm, tol_deg):
    env = gym.make(ENV_ID, success_tol_mm=tol_mm, success_tol_deg=tol_deg, success_hold_s=0.14)
    assert env.unwrapped.success_tol_m == tol_mm / 1e3 and env.unwrapped.success_tol_rad == math.radians(tol_deg)
    run = _run(env, psvs_sim.PBVSPolicy.for_env(env), 4, 500)
    reset_info = run[0][1]
    assert not (reset_info["lost"] or reset_info["is_success"] or reset_info["action_nonfinite"])
    since, expected = None, None
    for k, (_, info, r, term) in enumerate(run[1:], 1):
        assert info["reward_lost"] == 0.0
        inside = info["true_position_error_mm"] < tol_mm and info["true_orientation_error_deg"] < tol_deg
        since = (since if since is not None else info["sim_time_s"]) if inside else None
        if since is not None and info["sim_time_s"] - since >= 0.14 - 1e-9:
            expected = k
            break
    assert expected is not None and expected == len(run) - 1  # it ended on that step, not before
    *before, (_, last, r, term) = run[1:]
    assert term and last["is_success"] and last["reward_success"] == 10.0
    assert not any(info["is_success"] for _, info, _, _ in before)
    assert all(info["reward_success"] == 0.0 for _, info, _, _ in before)
    # 0.14 s is 5 steps of 28 ms: inside on the first step of the hold and on 5 more
    assert all(info["true_position_error_mm"] < tol_mm for _, info, _, _ in run[-6:])
    env.close()


def test_a_zero_hold_time_succeeds_on_the_first_step_inside():
    env = gym.make(ENV_ID, success_tol_mm=3.0, success_tol_deg=1.0, success_hold_s=0.0)
    run = _run(env, psvs_sim.PBVSPolicy.for_env(env), 4, 500)
    _, last, _, term = run[-1]
    assert term and last["is_success"]
    assert last["true_position_error_mm"] < 3.0 and last["true_orientation_error_deg"] < 1.0
    assert not any(i["true_position_error_mm"] < 3.0 and i["true_orientation_error_deg"] < 1.0 for _, i, _, _ in run[1:-1])
    env.close()


def test_a_start_without_the_target_in_view_observes_no_estimate():
    hidden = [{"led": k, "view": "both", "start_s": 0.0, "end_s": 1.0} for k in range(3)]
    env = gym.make(ENV_ID, disturbances={"occlusions": hidden})
    obs, info = env.reset(seed=0)
    assert obs.shape == (20,) and env.observation_space.contains(obs)
    assert not info["tracked"] and obs[6] == 0.0
    np.testing.assert_array_equal(obs[:6], np.zeros(6))
    env.close()


def test_the_state_observation_holds_the_tob_and_flange_poses_of_the_simulation():
    from scipy.spatial.transform import Rotation

    env = gym.make(ENV_ID, obs_mode="state")
    obs, _ = env.reset(seed=1)
    obs, *_ = env.step(np.full(6, 0.3, dtype=np.float32))
    w = env.unwrapped.session.world
    for at, T in ((18, w.T_world_tob), (25, w.T_world_flange())):
        np.testing.assert_allclose(obs[at:at + 3], T[:3, 3], rtol=0, atol=1e-12)
        q = obs[at + 3:at + 7]
        # SciPy's (x, y, z, w) against MuJoCo's (w, x, y, z), up to the sign
        expected = np.roll(Rotation.from_matrix(T[:3, :3]).as_quat(), 1)
        assert min(np.abs(q - expected).max(), np.abs(q + expected).max()) < 1e-12
    env.close()


def test_lost_comes_after_the_timeout_without_tracking_and_costs_the_steps_left_to_the_horizon():
    env = gym.make(ENV_ID, lost_timeout_s=0.5, horizon_steps=300)
    away = np.array([0.0, 0.0, -1.0, 1.0, 0.0, 0.0], dtype=np.float32)
    run = _run(env, lambda obs: away, 2, 500)
    start_cost = -(run[0][1]["reward_position"] + run[0][1]["reward_orientation"])
    since, expected = None, None
    for k, (_, info, _, _) in enumerate(run[1:], 1):
        since = None if info["tracked"] else (info["sim_time_s"] if since is None else since)
        if since is not None and info["sim_time_s"] - since >= 0.5 - 1e-9:
            expected = k
            break
    assert expected is not None and expected == len(run) - 1
    _, last, _, term = run[-1]
    assert term and last["lost"] and not last["is_success"]
    assert not any(info["lost"] for _, info, _, _ in run[1:-1])
    assert last["reward_lost"] == pytest.approx(-start_cost * (300 - expected), rel=1e-12)
    # untracked: the estimate is unknown, the pose observation keeps the last one and says so
    assert math.isnan(last["estimated_position_error_mm"]) and math.isnan(last["estimated_orientation_error_deg"])
    assert run[-1][0][6] == 0.0
    env.close()


def test_pose_observation_is_the_estimate_the_tracking_flag_the_frame_age_and_the_joint_state():
    env = gym.make(ENV_ID)
    base = env.unwrapped
    rng = np.random.default_rng(3)
    obs, info = env.reset(seed=5)
    for _ in range(6):
        obs, _, _, _, info = env.step(rng.uniform(-0.5, 0.5, 6).astype(np.float32))
        res = base.session.loop.frame.result
        assert res.status == "found" and info["tracked"] and obs[6] == 1.0
        # the estimated PBVS error from the frame's pose: t = translation of c*M_c, theta u its rotation
        T_err = base.session.T_cam_tob_desired @ invert_pose(res.T_cam_tob)
        assert np.linalg.norm(obs[:3]) == pytest.approx(np.linalg.norm(T_err[:3, 3]), rel=1e-9)
        assert np.linalg.norm(obs[:3]) * 1e3 == pytest.approx(info["estimated_position_error_mm"], rel=1e-12)
        assert math.degrees(np.linalg.norm(obs[3:6])) == pytest.approx(info["estimated_orientation_error_deg"],
                                                                       rel=1e-12)
        loop = base.session.loop
        assert obs[7] == pytest.approx(loop.time - loop.frame.exposure_s, abs=1e-12) and 0.0 <= obs[7] < 0.2
        np.testing.assert_array_equal(obs[8:14], base.session.world.q)
        np.testing.assert_array_equal(obs[14:20], base.session.world.qd)
    env.close()


def test_features_observation_is_the_frames_pixels_clipped_with_validity_flags():
    env = gym.make(ENV_ID, obs_mode="features")
    base = env.unwrapped
    obs, _ = env.reset(seed=5)
    w, h = base.session.world.config.width_px, base.session.world.config.height_px
    res = base.session.loop.frame.result
    uv = np.concatenate([res.uv_left, res.uv_right])
    assert np.all(np.isfinite(uv))
    np.testing.assert_array_equal(obs[:12], np.clip(uv, -0.5, [w - 0.5, h - 0.5]).ravel())
    np.testing.assert_array_equal(obs[12:], np.ones(6))
    # drive the target out of view: unseen LEDs read 0 with a 0 flag, seen ones their pixels
    away = np.array([0.0, 0.0, -1.0, 1.0, 0.0, 0.0], dtype=np.float32)
    unseen = 0
    for _ in range(200):
        obs, _, term, _, _ = env.step(away)
        res = base.session.loop.frame.result
        uv = np.concatenate([res.uv_left, res.uv_right])
        seen = np.all(np.isfinite(uv), axis=1)
        unseen += not seen.all()
        np.testing.assert_array_equal(obs[12:], seen.astype(float))
        np.testing.assert_array_equal(obs[:12].reshape(6, 2)[~seen], 0.0)
        np.testing.assert_array_equal(obs[:12].reshape(6, 2)[seen], np.clip(uv[seen], -0.5, [w - 0.5, h - 0.5]))
        assert env.observation_space.contains(obs)
        if term:
            break
    assert term and unseen > 20  # the drive-away lost the LEDs (about 35 steps before it ends lost)
    env.close()


def test_the_spaces_are_the_documented_tables():
    env = gym.make(ENV_ID)
    base = env.unwrapped
    lim = base.session.limits
    lo_q, hi_q, v = (np.asarray(x, dtype=float) for x in (lim.lower, lim.upper, lim.velocity))
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (6,), np.float32)
    space = env.observation_space
    inf3, pi3 = np.full(3, np.inf), np.full(3, np.pi)
    np.testing.assert_array_equal(space.low, np.r_[-inf3, -pi3, 0.0, 0.0, lo_q, -v])
    np.testing.assert_array_equal(space.high, np.r_[inf3, pi3, 1.0, np.inf, hi_q, v])
    env.close()
    env = gym.make(ENV_ID, obs_mode="features")
    cfg = env.unwrapped.session.world.config
    np.testing.assert_array_equal(env.observation_space.low, np.r_[np.full(12, -0.5), np.zeros(6)])
    np.testing.assert_array_equal(env.observation_space.high,
                                  np.r_[np.tile([cfg.width_px - 0.5, cfg.height_px - 0.5], 6), np.ones(6)])
    env.close()


def test_modes_given_as_strings_built_at_run_time_are_compared_by_value():
    """As read from a file or a command line: equal to the literals, other objects."""
    env = gym.make(ENV_ID, obs_mode="".join(["po", "se"]))
    assert env.observation_space.shape == env.reset(seed=0)[0].shape == (20,)
    env.close()
    env = gym.make(ENV_ID, obs_mode="".join(["ima", "ge"]), render_mode="".join(["rgb_", "array"]),
                   render_camera="".join(["ps", "vs"]))
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.uint8 and obs.ndim == 3
    img = env.render()
    assert img.shape[2] == 3 and np.array_equal(img[..., 0], img[..., 2])  # the grey complex image, as RGB
    env.close()


def test_sensor_fast_overrides_a_scenario_that_renders():
    from psvs_sim.scenario import load_scenario

    scenario = load_scenario("paradigm1_random", sensor={"mode": "image"})
    env = gym.make(ENV_ID, scenario=scenario, sensor="fast")
    assert env.unwrapped.scenario.sensor.mode == "fast"
    env.close()


def test_a_start_inside_the_joint_limits_is_taken_as_given():
    env = gym.make(ENV_ID)
    base = env.unwrapped
    lim = base.session.limits
    q0 = 0.5 * (np.asarray(lim.lower) + np.asarray(lim.upper)) + 0.01
    env.reset(seed=0, options={"q0": q0})
    np.testing.assert_allclose(base.session.world.q, q0, rtol=0, atol=1e-12)
    env.close()


def test_an_env_made_without_the_registry_counts_the_lost_penalty_to_500_steps():
    from psvs_sim.envs.servo import ServoEnv

    env = ServoEnv(lost_timeout_s=0.3)
    assert env.spec is None
    _, info0 = env.reset(seed=2)
    start_cost = -(info0["reward_position"] + info0["reward_orientation"])
    away = np.array([0.0, 0.0, -1.0, 1.0, 0.0, 0.0], dtype=np.float32)
    for steps in range(1, 500):
        *_, term, _, info = env.step(away)
        if term:
            break
    assert info["lost"] and info["reward_lost"] == pytest.approx(-start_cost * (500 - steps), rel=1e-12)
    env.close()
