"""The target motions and the disturbance hooks of :mod:`psvs_sim.sim.disturbances`, each on its
own: the poses a motion gives against a second construction (scipy's rotation vectors and
slerp, linear interpolation written out), the seeded random walk against the statistics of a
Brownian motion, and the hooks against what they must set in the world and the sensor."""

import copy
import json

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim.geometry import make_pose
from psvs_sim.pathfile import TaughtPath, save_path
from psvs_sim.scenario.model import Occlusion, TargetMotion
from psvs_sim.sim.disturbances import (ConstantVelocity, MovingTarget, Occlusions, PathMotion, RandomWalk,
                                       motion_of)
from psvs_sim.sim.world import build_world

R0 = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
T0 = make_pose(R0, [0.40, -0.10, 0.25])


def test_constant_velocity_translates_and_rotates_about_base_axes():
    v, w = np.array([0.01, -0.02, 0.005]), np.array([0.1, 0.05, -0.2])
    m = ConstantVelocity(T0, v, w)
    m.reset(7)  # no state: the same poses after any reset
    for t in (0.0, 0.37, 2.5):
        T = m.pose(t)
        # a rotation at w (base axes) for t seconds is the rotation vector w t applied on the left
        np.testing.assert_allclose(T[:3, :3], Rotation.from_rotvec(w * t).as_matrix() @ R0, atol=1e-14)
        np.testing.assert_allclose(T[:3, 3], T0[:3, 3] + v * t, atol=1e-15)
        np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


def _walk(sigma, seed, dt, n):
    m = RandomWalk(T0, sigma)
    m.reset(seed)
    return m, np.array([m.pose(k * dt) for k in range(n + 1)])


def test_random_walk_increments_have_the_brownian_spread_and_keep_the_orientation():
    sigma, dt, n = 0.002, 0.05, 4000
    m, poses = _walk(sigma, 3, dt, n)
    np.testing.assert_array_equal(poses[0], T0)  # no offset at t = 0
    np.testing.assert_array_equal(poses[:, :3, :3], np.broadcast_to(R0, (n + 1, 3, 3)))
    steps = np.diff(poses[:, :3, 3], axis=0).ravel()  # 3 n independent N(0, sigma^2 dt) draws
    s = sigma * np.sqrt(dt)
    # mean: standard error s / sqrt(3n); std: standard error about s / sqrt(2 * 3n); 4 of each
    assert abs(steps.mean()) < 4 * s / np.sqrt(steps.size)
    assert steps.std() == pytest.approx(s, abs=4 * s / np.sqrt(2 * steps.size))
    # the offset is the sum of the increments (a walk, not fresh draws about the placement)
    np.testing.assert_allclose(poses[-1, :3, 3] - T0[:3, 3], np.diff(poses[:, :3, 3], axis=0).sum(axis=0), atol=1e-12)


def test_random_walk_spread_scales_with_the_square_root_of_the_step():
    """Sampled at 0.5 s instead of 0.05 s, the increments are sqrt(10) times wider (their sums
    over 10 small steps would be): the variance grows linearly in time."""
    sigma, n = 0.001, 3000
    _, poses = _walk(sigma, 4, 0.5, n)
    steps = np.diff(poses[:, :3, 3], axis=0).ravel()
    s = sigma * np.sqrt(0.5)
    assert steps.std() == pytest.approx(s, abs=4 * s / np.sqrt(2 * steps.size))


def test_random_walk_is_seeded_and_holds_between_and_at_repeated_instants():
    _, a = _walk(0.002, 5, 0.1, 20)
    _, b = _walk(0.002, 5, 0.1, 20)
    _, c = _walk(0.002, 6, 0.1, 20)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[1:, :3, 3], c[1:, :3, 3])
    # the loop asks for one instant more than once (exposure, then end of cycle), and the same
    # instant may come as another float object: the walk must not move, nor its later draws change
    m = RandomWalk(T0, 0.002)
    m.reset(5)
    for k in range(21):
        t = k * 0.1
        first = m.pose(t)
        np.testing.assert_array_equal(m.pose(float(repr(t))), first)
        np.testing.assert_array_equal(first, a[k])
        if k:
            np.testing.assert_array_equal(m.pose(t - 0.05), first)  # an earlier instant: held


def test_random_walk_starts_at_the_placement_at_time_zero():
    """Over 600 seeds, the offset at t = 0.3 s is N(0, sigma^2 0.3) per axis (a Brownian motion
    from zero at t = 0): its spread within 4 standard errors, and never zero."""
    sigma, t = 0.002, 0.3
    m = RandomWalk(T0, sigma)
    offsets = []
    for seed in range(600):
        m.reset(seed)
        offsets.append(m.pose(t)[:3, 3] - T0[:3, 3])
    offsets = np.ravel(offsets)
    s = sigma * np.sqrt(t)
    assert np.all(offsets != 0.0)
    assert abs(offsets.mean()) < 4 * s / np.sqrt(offsets.size)
    assert offsets.std() == pytest.approx(s, abs=4 * s / np.sqrt(2 * offsets.size))


def test_random_walk_draws_are_its_own_stream():
    """A walk made and used without reset is that of seed 0 (the project's default seed), and
    its draws are not those of the loop's disturbance stream (``ServoLoop.disturbance_rng``,
    ``default_rng([seed, 1])``): the target's motion and the frame drops are independent."""
    fresh = RandomWalk(T0, 0.002)
    _, seeded = _walk(0.002, 0, 0.1, 10)
    np.testing.assert_array_equal([fresh.pose(k * 0.1) for k in range(11)], seeded)
    for seed in (0, 1, 2):
        _, poses = _walk(1.0, seed, 1.0, 4)  # sigma sqrt(dt) = 1: the increments are the draws
        draws = np.diff(poses[:, :3, 3], axis=0)
        loop_stream = np.random.default_rng([seed, 1]).normal(0.0, 1.0, (4, 3))
        assert np.abs(draws - loop_stream).min() > 1e-9


def test_random_walk_moves_by_its_own_generators_draws():
    """The offset is the running sum of the walk's draws: replaying a copy of its generator
    (the second construction) gives every position, the placement plus that sum."""
    m = RandomWalk(T0, 0.003)
    m.reset(8)
    replay, offset, last = copy.deepcopy(m._rng), np.zeros(3), 0.0
    for t in (0.05, 0.2, 0.21, 0.7):
        offset = offset + replay.normal(0.0, 0.003 * np.sqrt(t - last), 3)
        last = t
        np.testing.assert_allclose(m.pose(t)[:3, 3], T0[:3, 3] + offset, atol=1e-15)


def _taught(tmp_path=None):
    """Three samples from t = 1 s, 0.5 s apart: a 20 mm / 10 mm move and rotations about z."""
    t = np.array([1.0, 1.5, 2.0])
    states = np.array([[100.0, 0.0, 50.0, 0.0, 0.0, 0.0],
                       [120.0, 10.0, 50.0, 0.0, 0.0, 30.0],
                       [120.0, 20.0, 60.0, 0.0, 0.0, 40.0]])
    taught = TaughtPath(t, states, 0.5)
    return taught if tmp_path is None else save_path(tmp_path / "path.json", taught)


def _expected_path_pose(taught, speed, t):
    """A second construction: the taught poses moved onto T0 (first onto the placement), the
    position linear and the rotation about z interpolated in its angle (slerp about a fixed
    axis is linear in the angle), on the time axis (t_s - t_s[0]) / speed, held at the ends."""
    P = taught.poses()
    shift = T0 @ np.linalg.inv(P[0])
    tt = np.clip(t, 0.0, (taught.t_s[-1] - taught.t_s[0]) / speed)
    tk = (taught.t_s - taught.t_s[0]) / speed
    angle = np.radians(np.interp(tt, tk, taught.states[:, 5]))
    p = np.array([np.interp(tt, tk, P[:, i, 3]) for i in range(3)])
    return shift @ make_pose(Rotation.from_euler("z", angle).as_matrix(), p)


@pytest.mark.parametrize("speed", [2.0, 0.8])
def test_path_motion_starts_at_the_placement_and_interpolates_the_taught_poses(speed):
    taught = _taught()
    m = PathMotion(T0, taught, speed)
    m.reset(1)
    np.testing.assert_allclose(m.pose(0.0), T0, atol=1e-12)
    duration = 1.0 / speed
    for t in (-0.5, 0.0, 0.1, 0.25 / speed, 0.3 / speed, 0.5 / speed, 0.9 / speed, duration, duration + 3.0):
        np.testing.assert_allclose(m.pose(t), _expected_path_pose(taught, speed, t), atol=1e-12)


def _spec(text):
    """A target motion as a scenario file gives it: its kind a string read from JSON (not the
    interned literal of the code)."""
    return TargetMotion.from_dict(json.loads(text), "target_motion")


def test_motion_of_builds_each_scenario_motion(tmp_path):
    assert motion_of(_spec('{"kind": "none"}'), T0) is None
    assert motion_of(_spec('{"kind": "operator", "shape": "circle"}'), T0) is None  # built by the teach layer
    cv = motion_of(_spec('{"kind": "constant_velocity", "velocity_mm_s": [10, 0, -5], '
                         '"angular_velocity_deg_s": [0, 0, 90]}'), T0)
    T = cv.pose(1.0)  # mm/s and deg/s: 10 mm along x, 5 mm down, a quarter turn about base z
    np.testing.assert_allclose(T[:3, 3], T0[:3, 3] + [0.010, 0.0, -0.005], atol=1e-15)
    np.testing.assert_allclose(T[:3, :3], Rotation.from_euler("z", 90, degrees=True).as_matrix() @ R0, atol=1e-14)
    rw = motion_of(_spec('{"kind": "random_walk", "sigma_mm_per_sqrt_s": 2}'), T0)
    assert isinstance(rw, RandomWalk) and rw.sigma == pytest.approx(0.002, rel=1e-15)
    path = json.dumps(str(_taught(tmp_path)))
    pm = motion_of(_spec(f'{{"kind": "path", "file": {path}, "speed": 2}}'), T0)
    np.testing.assert_allclose(pm.pose(0.3), _expected_path_pose(_taught(), 2.0, 0.3), atol=1e-9)


def test_occlusion_mask_covers_its_views_and_half_open_window():
    occ = Occlusions([Occlusion(0, "left", 1.0, 1.5), Occlusion(2, "right", 1.2, 2.0), Occlusion(1, "both", 0.0, 0.1)])
    expect = {0.0: [(0, 1), (1, 1)], 0.05: [(0, 1), (1, 1)], 0.1: [], 0.99: [], 1.0: [(0, 0)],
              1.2: [(0, 0), (1, 2)], 1.5: [(1, 2)], 1.99: [(1, 2)], 2.0: []}
    for t, hidden in expect.items():
        m = np.zeros((2, 3), dtype=bool)
        for view, led in hidden:
            m[view, led] = True
        np.testing.assert_array_equal(occ.mask(t), m, err_msg=f"t = {t}")


class _Loop:
    def __init__(self, world=None):
        self.world, self.time, self.hidden = world, 0.0, []
        self.sensor = self

    def hide(self, mask):
        self.hidden.append(np.array(mask))


def test_occlusion_hook_hides_at_reset_and_at_each_exposure():
    occ = Occlusions([Occlusion(1, "both", 0.0, 0.1)])
    loop = _Loop()
    occ.reset(loop, 0)
    loop.time = 0.2
    occ.before_exposure(loop)
    np.testing.assert_array_equal(loop.hidden[0], [[False, True, False]] * 2)
    np.testing.assert_array_equal(loop.hidden[1], np.zeros((2, 3), dtype=bool))


@pytest.fixture(scope="module")
def world():
    return build_world()


def test_moving_target_places_the_tob_at_its_motion_and_updates_the_kinematics(world):
    loop = _Loop(world)
    cv = MovingTarget(ConstantVelocity(T0, [0.01, 0.0, 0.0], [0.0, 0.0, 0.2]))
    cv.reset(loop, 0)  # the motion's instant 0 (the placement), not an earlier or later one
    np.testing.assert_allclose(world.T_world_tob, T0, atol=1e-12)
    motion = RandomWalk(T0, 0.01)
    hook = MovingTarget(motion)
    hook.reset(loop, 9)  # reseeds the motion and puts the TOB at pose(0), the placement
    np.testing.assert_allclose(world.T_world_tob, T0, atol=1e-12)
    ref = RandomWalk(T0, 0.01)
    ref.reset(9)
    body = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, "tob")
    for t in (0.1, 0.3):
        loop.time = t
        hook.before_exposure(loop)
        expect = ref.pose(t)
        np.testing.assert_allclose(world.T_world_tob, expect, atol=1e-12)
        loop.time = t + 0.02
        hook.after_cycle(loop)
        expect = ref.pose(t + 0.02)
        np.testing.assert_allclose(world.T_world_tob, expect, atol=1e-12)
        # the body's frame (what renders and the reward read) follows without a physics step
        np.testing.assert_allclose(world.data.xpos[body], expect[:3, 3], atol=1e-12)
