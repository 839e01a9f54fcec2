"""Track-v1 and Replay-v1: Gymnasium checks, determinism, baselines, bad actions."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.spatial.transform import Rotation

import psvs_sim
from psvs_sim.envs.replay import ReplayEnv, ReplayPolicy
from psvs_sim.envs.track import TrackEnv
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, pose_error
from psvs_sim.pathfile import TaughtPath
from psvs_sim.teach.operator import OperatorParams
from psvs_sim.teach.teach import make_operator

REWARD_TERMS = ("reward_position", "reward_orientation", "reward_effort", "reward_success", "reward_lost")


def _rollout(env, seed, n=15):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(1)
    out, rewards = [obs], []
    for _ in range(n):
        obs, r, *_ = env.step(rng.uniform(-0.2, 0.2, 6).astype(np.float32))
        out.append(obs)
        rewards.append(r)
    return np.array(out).tobytes() + np.array(rewards).tobytes()


# ---------------------------------------------------------------- Track-v1
@pytest.fixture(scope="module")
def track():
    e = gym.make("psvs_sim/Track-v1", shape="circle").unwrapped
    yield e
    e.close()


def test_track_check_env(track):
    check_env(track, skip_render_check=True)
    assert track.metadata["render_fps"] == pytest.approx(1 / 0.07)  # one frame per 70 ms step plays in real time


def test_track_is_deterministic_and_seed_draws_the_operator(track):
    assert _rollout(track, 5) == _rollout(track, 5)
    track.reset(seed=5)
    d5 = track.operator.duration
    track.reset(seed=6)
    assert track.operator.duration != d5


def test_track_pbvs_keeps_the_moving_target_to_the_end():
    env = gym.make("psvs_sim/Track-v1")
    obs, info = env.reset(seed=0)
    assert info["true_position_error_mm"] < 5.0  # at the goal up to the wobble about the 126 mm pin
    policy = psvs_sim.PBVSPolicy.for_env(env)
    duration, dt = env.unwrapped.operator.duration, env.unwrapped.scenario.timing.control_dt
    worst = 0.0
    for _ in range(1000):
        obs, r, term, trunc, info = env.step(policy(obs))
        worst = max(worst, info["true_position_error_mm"])
        t = info["sim_time_s"]
        assert info["path_time_s"] == t and info["path_duration_s"] == duration
        assert info["path_progress"] == pytest.approx(min(t / duration, 1.0), rel=1e-15)
        assert r == pytest.approx(sum(info[k] for k in REWARD_TERMS), rel=1e-12, abs=1e-12)
        assert info["reward_lost"] == 0.0
        if term or trunc:
            break
        # no success (and no bonus) before the operator's last step, however close PBVS keeps the TOB
        assert not info["is_success"] and info["reward_success"] == 0.0
    assert term and info["is_success"] and info["path_progress"] == 1.0
    assert info["reward_success"] == 10.0  # completion_bonus's documented default
    assert t >= duration > t - dt  # it ends on the first step at or after the operator's end
    assert 1.0 < worst < 60.0  # the target moves; PBVS lags but never loses it
    env.close()


def test_track_losing_the_target_costs_the_remaining_steps_at_the_larger_of_start_and_final_cost():
    env = gym.make("psvs_sim/Track-v1", shape="circle", completion_bonus=3.0)
    _, info0 = env.reset(seed=1)
    start_cost = -(info0["reward_position"] + info0["reward_orientation"])
    away = np.array([0.0, 0.0, -1.0, 1.0, 0.0, 0.0], dtype=np.float32)
    steps = 0
    while True:
        _, r, term, trunc, info = env.step(away)
        steps += 1
        if term or trunc:
            break
        assert info["reward_lost"] == 0.0
    final_cost = -(info["reward_position"] + info["reward_orientation"])
    assert info["lost"] and term and not info["is_success"] and info["reward_success"] == 0.0
    assert info["reward_lost"] == pytest.approx(-max(start_cost, final_cost) * (1300 - steps), rel=1e-12)
    assert r == pytest.approx(sum(info[k] for k in REWARD_TERMS), rel=1e-12)
    env.close()


@pytest.mark.parametrize("seed", [0, 7])
def test_track_seed_draws_the_operator_that_make_operator_gives_for_its_first_draw(track, seed):
    """The documented rule that rebuilds any episode's operator from its seed."""
    track.reset(seed=seed)
    expected = make_operator(track.session.world.model, track.session.T_world_tob, "circle", OperatorParams(),
                             int(np.random.default_rng(seed).integers(2**63 - 1)))[0]
    assert track.operator.duration == expected.duration
    t = np.linspace(0.0, expected.duration, 7)
    np.testing.assert_array_equal(track.operator.poses(t), expected.poses(t))


def test_track_seeds_give_distinct_operators(track):
    durations = set()
    for seed in range(20):
        track.reset(seed=seed)
        durations.add(track.operator.duration)
    assert len(durations) == 20


def test_track_runs_the_operator_it_is_given():
    slow = OperatorParams(speed_mps=0.006)
    env = gym.make("psvs_sim/Track-v1", shape="circle", operator=slow).unwrapped
    env.reset(seed=2)
    assert env.operator_params is slow
    expected = make_operator(env.session.world.model, env.session.T_world_tob, "circle", slow,
                             int(np.random.default_rng(2).integers(2**63 - 1)))[0]
    assert env.operator.duration == expected.duration
    env.close()


def test_track_arguments_are_keyword_only(track):
    with pytest.raises(TypeError):
        TrackEnv(None, "circle")
    with pytest.raises(TypeError):
        track.reset(3)


def test_track_image_observations_see_the_moving_target():
    e = TrackEnv(obs_mode="image", shape="circle")
    try:
        obs, _ = e.reset(seed=0)
        for _ in range(3):
            obs, r, term, trunc, info = e.step(np.zeros(6, np.float32))
        assert obs.shape == e.observation_space.shape and obs.dtype == np.uint8
        # the LEDs' glows (below full scale) lit in the newest frame, on the dark scene of the LED exposure
        assert info["tracked"] and obs.max() > 80 and np.median(obs) < 10
    finally:
        e.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_track_make_vec(mode):
    v = gym.make_vec("psvs_sim/Track-v1", num_envs=2, vectorization_mode=mode, shape="circle")
    try:
        obs, _ = v.reset(seed=[0, 1])
        for _ in range(3):
            obs, r, term, trunc, info = v.step(np.zeros((2, 6), np.float32))
        assert obs.shape == (2, 20) and np.all(np.isfinite(r)) and r[0] != r[1]  # two operators, two seeds
    finally:
        v.close()


def test_track_bad_arguments(track):
    with pytest.raises(InvalidInputError, match="shape"):
        TrackEnv(shape="star")
    with pytest.raises(InvalidInputError, match="success_tol_mm"):
        TrackEnv(success_tol_mm=1.0)
    with pytest.raises(InvalidInputError, match="reset options"):
        track.reset(options={"initial_state": "paper"})
    # kinds that sort before and after "operator"
    for motion in ({"kind": "none"}, {"kind": "random_walk", "sigma_mm_per_sqrt_s": 1.0}):
        with pytest.raises(InvalidInputError, match="needs a scenario whose target_motion is 'operator'"):
            TrackEnv(disturbances={"target_motion": motion})


# ---------------------------------------------------------------- Replay-v1
@pytest.fixture(scope="module")
def short_path():
    """The TOB moved 30, -20, 10 mm from the paradigm-1 goal with a cosine profile, at rest at both ends."""
    from psvs_sim.robot import solve_ik
    from psvs_sim.sim.servo import paradigm1_setup

    servo = paradigm1_setup("fast", noise=False)
    T_goal = servo.T_world_tob
    q_goal = solve_ik(servo.kin, servo.T_world_flange_goal, q0=servo.q0).q
    servo.close()
    t = np.arange(50) * 0.07
    w = 0.5 * (1 - np.cos(np.pi * t / t[-1]))
    poses = np.array([make_pose(T_goal[:3, :3], T_goal[:3, 3] + [0.03 * wi, -0.02 * wi, 0.01 * wi]) for wi in w])
    return TaughtPath.from_poses(t, poses, 0.07, {"q_start_rad": q_goal.tolist()})


@pytest.fixture(scope="module")
def replay(short_path):
    e = gym.make("psvs_sim/Replay-v1", path=short_path, K=4).unwrapped
    yield e
    e.close()


def test_replay_check_env_and_observation_layout(replay):
    check_env(replay, skip_render_check=True)
    obs, _ = replay.reset(seed=0)
    assert obs.shape == (20 + 7 * 4,)
    assert np.allclose(obs[:3], replay.plan.tool_targets[0][:3, 3], atol=1e-6)  # starts on the path
    assert np.allclose(obs[7:10], replay.plan.tool_targets[1][:3, 3])  # the next sample
    assert np.allclose(obs[28:31], replay.plan.tool_targets[4][:3, 3])  # the K-th next sample


def test_replay_is_deterministic(replay):
    assert _rollout(replay, 0) == _rollout(replay, 0)


def test_replay_baseline_follows_the_path(replay):
    obs, _ = replay.reset(seed=0)
    policy = ReplayPolicy(replay)
    for _ in range(500):
        obs, r, term, trunc, info = replay.step(policy(obs))
        if term:
            break
    assert term and info["is_success"] and info["max_position_error_mm"] < 2.0


def test_replay_bad_actions(replay):
    replay.reset(seed=0)
    with pytest.raises(InvalidInputError, match="shape"):
        replay.step(np.zeros(5))
    q = replay._world.q.copy()
    _, _, _, _, info = replay.step(np.full(6, np.nan))
    assert info["action_nonfinite"] and np.all(np.isfinite(replay._world.q))
    assert np.max(np.abs(replay._world.q - q)) < 1e-3  # braking from rest: no jump


def test_replay_registered_and_builds_from_a_file(tmp_path, short_path):
    from psvs_sim.pathfile import save_path

    f = save_path(tmp_path / "p.json", short_path)
    env = gym.make("psvs_sim/Replay-v1", path=str(f))
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


def _tool_pose(base):
    """The tool's pose from MuJoCo's flange (world frame = base frame), not the env's Pinocchio one."""
    return base._world.T_world_flange() @ base.plan.T_flange_tool


def _pose7_scipy(T):
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    q = np.array([w, x, y, z])
    return np.concatenate([T[:3, 3], q if w >= 0 else -q])


def test_replay_reset_starts_on_the_path_with_nothing_earned(replay):
    _, info = replay.reset(seed=0)
    assert info["path_index"] == 0 and info["sim_time_s"] == 0.0 and info["max_position_error_mm"] == 0.0
    assert not info["is_success"] and info["reward_success"] == 0.0 and info["reward_effort"] == 0.0
    assert not info["action_nonfinite"]
    # the plan's IK of the first sample: measured 2.5e-4 mm and 1.5e-5 deg off it
    assert info["position_error_mm"] < 1e-3 and info["orientation_error_deg"] < 1e-4


def test_replay_observation_and_info_follow_the_simulated_tool_to_the_end_of_the_path(replay):
    """Each step is one 28 ms cycle and one path sample: the path index counts the steps, the
    progress is index / (M - 1), the errors are MuJoCo's tool against the reference at that
    index (SciPy's angle), the maximum is the running maximum, the next K samples repeat the
    last one at the end, and the episode ends there (the baseline's worst error: 0.51 mm)."""
    base, K = replay, replay.K
    refs, M = base.plan.tool_targets, len(base.plan.tool_targets)
    obs, _ = base.reset(seed=0)
    policy = ReplayPolicy(base)
    worst = 0.0
    for n in range(1, M + 1):
        obs, r, term, trunc, info = base.step(policy(obs))
        k = min(n, M - 1)
        T_tool, T_ref = _tool_pose(base), refs[k]
        pos = np.linalg.norm(T_tool[:3, 3] - T_ref[:3, 3])
        rot = Rotation.from_matrix(T_ref[:3, :3].T @ T_tool[:3, :3]).magnitude()
        worst = max(worst, pos)
        assert info["path_index"] == k and info["sim_time_s"] == pytest.approx(n * 0.028, rel=1e-12)
        # MuJoCo's flange against Pinocchio's: 3.6e-11 relative in position (the rewards' test)
        assert info["position_error_mm"] == pytest.approx(pos * 1e3, rel=1e-9)
        assert info["max_position_error_mm"] == pytest.approx(worst * 1e3, rel=1e-9)
        assert info["orientation_error_deg"] == pytest.approx(np.degrees(rot), abs=1e-10)
        np.testing.assert_allclose(obs[:7], _pose7_scipy(T_tool), rtol=0, atol=1e-9)
        nxt = [_pose7_scipy(refs[min(k + 1 + i, M - 1)]) for i in range(K)]
        np.testing.assert_allclose(obs[7:7 + 7 * K], np.concatenate(nxt), rtol=0, atol=1e-12)
        w = base._world
        np.testing.assert_array_equal(obs[7 + 7 * K:13 + 7 * K], w.data.qpos[w.qpos_adr])
        np.testing.assert_array_equal(obs[13 + 7 * K:19 + 7 * K], w.data.qvel[w.dof_adr])
        assert obs[-1] == pytest.approx(k / (M - 1), rel=1e-15)
        assert term == (k == M - 1) and not trunc
        assert info["is_success"] == term and info["reward_success"] == (10.0 if term else 0.0)
    # one step past the end (Gymnasium leaves it to the env): the path holds its last sample
    assert n == M and info["path_index"] == M - 1 and obs[-1] == 1.0


def _mm_of(x_m):
    """A length in mm whose conversion by the env (mm / 1e3) gives exactly ``x_m``."""
    mm = x_m * 1e3
    for _ in range(8):
        if mm / 1e3 == x_m:
            return mm
        mm = np.nextafter(mm, np.inf if mm / 1e3 < x_m else -np.inf)
    raise AssertionError(f"no double in mm gives {x_m!r} m")


def _compared_error(base, k):
    """The position error (m) as the env compares it with its thresholds, to the last bit: its
    own (Pinocchio) tool pose against the reference k by geometry.pose_error. Only to set a
    threshold equal to it; the errors checked are MuJoCo's (they differ by about 1e-11)."""
    return pose_error(base.tool_pose(), base.plan.tool_targets[k])[0]


def _baseline_episode(env):
    """ReplayPolicy from the reset to the episode's end: the last step's info, the worst position
    error (m) by MuJoCo's tool, and the worst as the env compares it."""
    base = env.unwrapped
    obs, _ = env.reset(seed=0)
    policy, worst, compared = ReplayPolicy(env), 0.0, 0.0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        worst = max(worst, np.linalg.norm(_tool_pose(base)[:3, 3] - base.plan.tool_targets[info["path_index"]][:3, 3]))
        compared = max(compared, _compared_error(base, info["path_index"]))
        if term or trunc:
            terms = ("reward_position", "reward_orientation", "reward_effort", "reward_success")
            assert term and r == pytest.approx(sum(info[t] for t in terms), rel=1e-12)
            assert info["path_index"] == len(base.plan.tool_targets) - 1
            return info, worst, compared


def test_replay_success_needs_every_error_below_the_tolerance_and_pays_the_bonus(short_path):
    free = gym.make("psvs_sim/Replay-v1", path=short_path, success_tol_mm=1000.0)
    _, worst, compared = _baseline_episode(free)
    free.close()
    assert 0.0005 < worst < 0.00051  # measured: 0.505 mm
    # tolerances 0.01 % either side of the worst error: the mm unit and the comparison with every
    # error; and the tolerance equal to it in doubles: "below" is strict
    for tol_mm, success in ((worst * 1e3 * (1 - 1e-4), False), (worst * 1e3 * (1 + 1e-4), True),
                            (_mm_of(compared), False)):
        env = gym.make("psvs_sim/Replay-v1", path=short_path, success_tol_mm=tol_mm, success_bonus=3.0)
        info, again, _ = _baseline_episode(env)
        assert again == worst and info["max_position_error_mm"] == pytest.approx(worst * 1e3, rel=1e-9)
        assert info["is_success"] == success and info["reward_success"] == (3.0 if success else 0.0)
        env.close()


def _drive_away(env, steps, action=(1.0,) * 6):
    """A constant joint action (default: every joint at its velocity limit) from the reset: the
    position errors (m) by MuJoCo's tool, those as the env compares them, and the step the
    episode terminated on (None if it did not)."""
    base = env.unwrapped
    env.reset(seed=0)
    errors, compared = [], []
    for n in range(1, steps + 1):
        *_, term, trunc, info = env.step(np.array(action, np.float32))
        errors.append(np.linalg.norm(_tool_pose(base)[:3, 3] - base.plan.tool_targets[n][:3, 3]))
        compared.append(_compared_error(base, n))
        if term:
            assert not info["is_success"] and info["reward_success"] == 0.0
            return errors, compared, n
    return errors, compared, None


def test_replay_aborts_on_the_first_step_beyond_abort_mm(short_path):
    free = gym.make("psvs_sim/Replay-v1", path=short_path, abort_mm=1000.0)
    errors, compared, end = _drive_away(free, 30)
    free.close()
    # measured: 20.5 mm at step 14 (16.1 at 13); the path ends at step 123
    assert end is None and errors[12] < 0.020 < errors[13]
    # abort_mm 0.01 % either side of step 14's error and equal to it in doubles: the unit and the
    # strict comparison
    for abort_mm, expected in ((errors[13] * 1e3 * (1 - 1e-4), 14), (errors[13] * 1e3 * (1 + 1e-4), 15),
                               (_mm_of(compared[13]), 15)):
        env = gym.make("psvs_sim/Replay-v1", path=short_path, abort_mm=abort_mm)
        again, _, end = _drive_away(env, 30)
        np.testing.assert_array_equal(again, errors[:end])  # the same deterministic drive
        assert end == expected, abort_mm
        env.close()
    # the documented default, 50 mm: joint 1 alone at 2 % of its limit passes it by 0.68 mm on
    # step 47 (measured), so 51 mm would end a step later
    env = gym.make("psvs_sim/Replay-v1", path=short_path)
    errors, _, end = _drive_away(env, 60, action=(0.02, 0, 0, 0, 0, 0))
    assert end == 47 and errors[-2] < 0.050 < errors[-1] < 0.051
    env.close()


def test_replay_default_success_tolerance_is_2_mm(short_path):
    """The baseline's first three actions pushed by +0.004 on every joint: its worst error
    becomes 2.31 mm (measured), above the default tolerance."""
    env = gym.make("psvs_sim/Replay-v1", path=short_path)
    base = env.unwrapped
    obs, _ = env.reset(seed=0)
    policy, worst, n = ReplayPolicy(env), 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs) + np.float32(0.004 if n < 3 else 0.0))
        n += 1
        worst = max(worst, np.linalg.norm(_tool_pose(base)[:3, 3] - base.plan.tool_targets[n][:3, 3]))
        if term or trunc:
            break
    assert term and n == 123 and 0.002 < worst < 0.003
    assert not info["is_success"] and info["reward_success"] == 0.0
    env.close()


# half of each speed along x and about z; measured off by at most 4.8e-6, 3e-5, 3e-5 m/s and
# 1.7e-4, 4.2e-5, 8.3e-5 rad/s at (0.05, 0.2), 1.9e-5, 8.5e-6, 2.9e-5 m/s and 5.2e-4, 5.4e-5,
# 8.9e-5 rad/s at the documented defaults (0.1, 0.3) (the resolver's damping, the arc); the
# bounds are about 3 times those
@pytest.mark.parametrize("speeds, v_tol, w_tol", [
    ((0.05, 0.2), [1.5e-5, 1e-4, 1e-4], [5e-4, 1.5e-4, 2.5e-4]),
    ((None, None), [6e-5, 3e-5, 9e-5], [1.6e-3, 1.6e-4, 2.7e-4])])
def test_replay_twist_actions_scale_to_the_given_speeds_in_the_tool_frame(short_path, speeds, v_tol, w_tol):
    given = {} if speeds[0] is None else {"max_linear_speed": speeds[0], "max_angular_speed": speeds[1]}
    linear, angular = (0.1, 0.3) if speeds[0] is None else speeds
    env = gym.make("psvs_sim/Replay-v1", path=short_path, action_mode="twist", **given)
    base = env.unwrapped
    env.reset(seed=0)
    prev = _tool_pose(base)
    for n in range(40):
        env.step(np.array([0.5, 0, 0, 0, 0, 0.5], np.float32))
        cur = _tool_pose(base)
        if n >= 25:  # past Ruckig's ramp-up (steady from about step 20)
            v = prev[:3, :3].T @ (cur[:3, 3] - prev[:3, 3]) / 0.028
            w = Rotation.from_matrix(prev[:3, :3].T @ cur[:3, :3]).as_rotvec() / 0.028
            assert np.all(np.abs(v - [linear / 2, 0, 0]) < v_tol), v
            assert np.all(np.abs(w - [0, 0, angular / 2]) < w_tol), w
        prev = cur
    env.close()


def test_replay_observation_space_bounds(replay):
    from psvs_sim.robot import load_limits
    from psvs_sim.scenario import load_scenario

    lim, K = load_limits(load_scenario("paradigm2").robot), replay.K  # a path without provenance: paradigm 2's
    space = replay.observation_space
    n = 7 * (K + 1)
    pose_lo = np.tile(np.r_[[-np.inf] * 3, [-1.0] * 4], K + 1)
    np.testing.assert_array_equal(space.low, np.r_[pose_lo, lim.lower, [-np.inf] * 6, 0.0])
    np.testing.assert_array_equal(space.high, np.r_[-pose_lo, lim.upper, [np.inf] * 6, 1.0])
    assert space.shape == (n + 13,) and space.dtype == np.float64
    a = replay.action_space
    assert a.shape == (6,) and a.dtype == np.float32 and np.all(a.low == -1.0) and np.all(a.high == 1.0)


def test_replay_renders_the_overview_only_in_rgb_array_mode(short_path, replay):
    assert replay.render() is None
    for mode in ("rgb_array", "".join(["rgb_", "array"])):  # also a mode read at run time
        env = gym.make("psvs_sim/Replay-v1", path=short_path, render_mode=mode)
        env.reset(seed=0)
        img = env.render()
        assert img.shape == (480, 640, 3) and img.dtype == np.uint8 and img.std() > 5  # a scene, not a blank
        env.close()


def test_replay_policy_is_the_plans_next_velocity_plus_the_gain_times_the_position_error(replay):
    obs, _ = replay.reset(seed=0)
    q = obs[7 + 7 * replay.K:13 + 7 * replay.K]
    plan, v_lim = replay.plan, np.asarray(replay._kin.limits.velocity)
    for gain, policy in ((4.0, ReplayPolicy(replay)), (1.5, ReplayPolicy(replay, gain=1.5))):
        expected = np.clip((plan.qd[1] + gain * (plan.q[1] - q)) / v_lim, -1, 1)
        np.testing.assert_allclose(policy(obs), expected, rtol=1e-6, atol=1e-7)  # float32 actions
    # the path's last two samples (progress (M - 2) / (M - 1) and 1) both aim at the last one
    M = len(plan.tau_s)
    for k in (M - 2, M - 1):
        late = obs.copy()
        late[-1] = k / (M - 1)
        expected = np.clip((plan.qd[M - 1] + 4.0 * (plan.q[M - 1] - q)) / v_lim, -1, 1)
        np.testing.assert_allclose(ReplayPolicy(replay)(late), expected, rtol=1e-6, atol=1e-7)
    # joints 0.1 rad off either way: at a gain of 100 every action is clipped to the bound of its sign
    far = obs.copy()
    far[7 + 7 * replay.K:13 + 7 * replay.K] += [0.1, -0.1] * 3
    np.testing.assert_array_equal(ReplayPolicy(replay, gain=100.0)(far), [-1.0, 1.0] * 3)
    # an action mode read at run time (a config file, a command line) is still the joint mode
    env = ReplayEnv(path=replay.taught, action_mode="".join(["jo", "int"]), K=replay.K)
    np.testing.assert_array_equal(ReplayPolicy(env)(obs), ReplayPolicy(replay)(obs))
    env.close()


def test_replay_bad_arguments(short_path, replay):
    bad = [({"action_mode": "cartesian"}, "action_mode"), ({"render_mode": "human"}, "render_mode"),
           ({"K": 0}, "K must lie in"), ({"K": 1001}, "K must lie in"), ({"success_tol_mm": 0.0}, "success_tol_mm"),
           ({"abort_mm": -1.0}, "abort_mm"), ({"max_linear_speed": 0.0}, "max_linear_speed"),
           ({"max_angular_speed": 0.0}, "max_angular_speed"), ({"colour": "red"}, r"unknown argument\(s\) \['colour'\]")]
    for kwargs, message in bad:
        with pytest.raises(InvalidInputError, match=message):
            ReplayEnv(path=short_path, **kwargs)
    with pytest.raises(InvalidInputError, match="reset options"):
        replay.reset(options={"initial_state": "paper"})
    twist = ReplayEnv(path=short_path, action_mode="twist", K=1000)  # the K bounds are inclusive
    with pytest.raises(InvalidInputError, match="action_mode='joint'"):
        ReplayPolicy(twist)
    twist.close()
