import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import psvs_sim
from psvs_sim.envs.servo import ServoEnv
from psvs_sim.errors import InvalidInputError

ENV_ID = "psvs_sim/Servo-v1"


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID)
    yield e
    e.close()


@pytest.mark.parametrize("obs_mode", ["pose", "features", "image", "state"])
def test_check_env(obs_mode):
    e = gym.make(ENV_ID, obs_mode=obs_mode, render_mode="rgb_array")
    check_env(e.unwrapped)  # with the registry's spec: Gymnasium checks determinism and render modes too
    obs, _ = e.reset(seed=0)
    assert e.observation_space.contains(obs)
    e.close()


def test_small_image_observations_for_training():
    e = gym.make(ENV_ID, obs_mode="image", sensor={"observation_image_size_px": [160, 120]})
    obs, _ = e.reset(seed=0)
    assert obs.shape == (120, 160, 1) and obs.dtype == np.uint8 and e.observation_space.contains(obs)
    full = e.unwrapped._loop.frame.image
    # area averaging: each observed pixel is the mean of a 4 x 4 block of the complex image
    assert abs(int(obs[60, 80, 0]) - full[240:244, 320:324].mean()) <= 0.5
    assert obs.max() > 10  # the LEDs survive the averaging
    e.close()


def test_same_seed_and_actions_give_identical_trajectories():
    def rollout():
        e = gym.make(ENV_ID)
        obs, _ = e.reset(seed=123)
        rng = np.random.default_rng(7)
        out = [obs]
        rewards = []
        for _ in range(20):
            obs, r, *_ = e.step(rng.uniform(-1, 1, 6).astype(np.float32))
            out.append(obs)
            rewards.append(r)
        e.close()
        return np.array(out), np.array(rewards)

    (o1, r1), (o2, r2) = rollout(), rollout()
    assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes()


def test_paper_initial_state_and_pbvs_policy_succeeds(env):
    obs, info = env.reset(seed=0, options={"initial_state": "paper"})
    assert info["true_position_error_mm"] > 100
    policy = psvs_sim.PBVSPolicy.for_env(env)
    for _ in range(500):
        obs, r, term, trunc, info = env.step(policy(obs))
        if term or trunc:
            break
    assert info["is_success"] and term and r > 5.0
    assert info["true_position_error_mm"] < 1.0


def run_policy(env, seeds):
    policy = psvs_sim.PBVSPolicy.for_env(env)
    results = []
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        for _ in range(500):
            obs, r, term, trunc, info = env.step(policy(obs))
            if term or trunc:
                break
        results.append((info["is_success"], info["sim_time_s"]))
    return results


def test_pbvs_policy_from_random_starts(env):
    res = run_policy(env, range(8))
    assert all(ok for ok, _ in res)


@pytest.mark.slow
def test_pbvs_policy_200_random_starts(env):
    res = run_policy(env, range(1000, 1200))
    ok = np.array([s for s, _ in res])
    times = np.array([t for s, t in res if s])
    print(f"success {ok.mean():.3f}; convergence time s: min {times.min():.2f} median {np.median(times):.2f} "
          f"p90 {np.percentile(times, 90):.2f} max {times.max():.2f}")
    assert ok.mean() >= 0.99


def test_bad_actions(env):
    env.reset(seed=3)
    with pytest.raises(InvalidInputError, match=r"shape \(6,\)"):
        env.step(np.zeros(5))
    with pytest.raises(InvalidInputError, match="shape"):
        env.step(np.zeros((2, 6)))
    # drive, then non-finite actions: the arm brakes, smoothly, and the flag is set
    for _ in range(15):
        env.step(np.array([1, 1, 1, 1, 1, 1], dtype=np.float32))
    base = env.unwrapped
    lim = base._limits
    qd_prev = base._world.qd.copy()
    for bad in ([np.nan] * 6, [np.inf, 0, 0, 0, 0, 0], [0, 0, -np.inf, 0, np.nan, 0]):
        obs, r, term, trunc, info = env.step(np.array(bad, dtype=np.float32))
        assert info["action_nonfinite"] and np.all(np.isfinite(obs)) and np.isfinite(r)
        qd = base._world.qd.copy()
        assert np.all(np.abs(qd - qd_prev) <= np.asarray(lim.acceleration) * 0.028)
        qd_prev = qd
    for _ in range(60):
        env.step(np.array([np.nan] * 6, dtype=np.float32))
    assert np.max(np.abs(base._world.qd)) < 1e-3  # came to rest
    # out of bounds is clipped: 100 behaves like 1
    env.reset(seed=4)
    o_big, *_ = env.step(np.full(6, 100.0, dtype=np.float32))
    env.reset(seed=4)
    o_one, *_ = env.step(np.ones(6, dtype=np.float32))
    assert o_big.tobytes() == o_one.tobytes()


def test_bad_arguments():
    with pytest.raises(InvalidInputError, match="obs_mode"):
        ServoEnv(obs_mode="pixels")
    with pytest.raises(InvalidInputError, match="action_mode"):
        ServoEnv(action_mode="torque")
    with pytest.raises(InvalidInputError, match="neither an argument"):
        ServoEnv(gian=2.0)
    e = ServoEnv()
    with pytest.raises(InvalidInputError, match="options"):
        e.reset(seed=0, options={"start": 1})
    with pytest.raises(InvalidInputError, match="must be a dict"):
        e.reset(seed=0, options="notadict")
    e.reset(seed=0)
    with pytest.raises(InvalidInputError, match="real numbers"):
        e.step(np.zeros(6) + 1j)
    with pytest.raises(InvalidInputError, match="real numbers"):
        e.step(np.array(["a"] * 6))
    with pytest.raises(InvalidInputError, match="not reachable"):
        e.reset(seed=0, options={"initial_state": (5000, 0, 0, 0, 0, 0)})
    e.close()


def test_joint_action_mode_moves_the_joint_within_limits():
    e = ServoEnv(action_mode="joint")
    e.reset(seed=0)
    q0 = e._world.q.copy()
    a = np.zeros(6, dtype=np.float32)
    a[5] = 0.5
    for _ in range(40):
        e.step(a)
    dq = e._world.q - q0
    assert dq[5] > 0.1 and np.all(np.abs(dq[:5]) < 1e-3)
    assert np.all(np.abs(e._world.qd) <= np.asarray(e._limits.velocity))
    e.close()


def test_render_rgb_array():
    e = gym.make(ENV_ID, render_mode="rgb_array", render_camera="psvs")
    e.reset(seed=0)
    img = e.render()
    # the LEDs' glows, below full scale (half a view's peak in eq. 1), on the dark scene of the LED exposure
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8 and 80 < img.max() < 255 and np.median(img) < 10
    e.close()
    e = gym.make(ENV_ID, render_mode="rgb_array")  # the default camera: a picture a person can read
    e.reset(seed=0)
    img = e.render()
    assert img.shape == (480, 640, 3) and img.std() > 5 and np.median(img) > 20
    assert e.metadata["render_fps"] == pytest.approx(1 / 0.028)
    e.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode):
    envs = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode=mode)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (4, 20)
    policy = psvs_sim.PBVSPolicy(twist_scale=envs.unwrapped.get_attr("twist_scale")[0]) if mode == "sync" else \
        psvs_sim.PBVSPolicy()
    for _ in range(5):
        obs, r, term, trunc, info = envs.step(policy(obs))
    assert obs.shape == (4, 20) and r.shape == (4,)
    # different seeds per sub-env: different starts
    assert len({round(float(x), 9) for x in obs[:, 0]}) == 4
    envs.close()
