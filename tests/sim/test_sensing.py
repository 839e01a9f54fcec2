import mujoco
import numpy as np

from psvs_sim.geometry import make_pose, rot_z, transform_points
from psvs_sim.sim.sensing import FastSensor, true_T_cam_tob
from psvs_sim.sim.servo import paradigm1_setup


def test_fast_sensor_leds_follow_the_arm_and_a_moved_tob():
    """The fast sensor's LED centres (world LEDs cached while the TOB stays) against the
    TOB pose in the camera frame, as the arm and then the TOB move."""
    s = paradigm1_setup("fast", noise=False)
    world = s.world
    sensor = FastSensor(world.config, world.target, np.random.default_rng(0), sigma_px=0.0)
    leds = world.target.led_positions()
    s.loop.reset(s.q0, s.T_world_tob, 0)
    for k, q in enumerate([s.q0, s.q0 + 0.02, s.q0 - 0.03]):
        if k == 2:  # the TOB moves: the cached world LEDs must not be reused
            world.set_tob_pose(make_pose(rot_z(0.1), [0.01, -0.02, 0.0]) @ s.T_world_tob)
        world.set_joint_state(q)
        expect = transform_points(true_T_cam_tob(world), leds)
        np.testing.assert_allclose(sensor.leds_cam(world), expect, atol=1e-12)


# --- the fast sensor's pixels, noise, occlusion and perception; the rendered sensor's masks ---

import dataclasses  # noqa: E402

import pytest  # noqa: E402

from psvs_sim.errors import InvalidInputError  # noqa: E402
from psvs_sim.optics.projection import project_pinhole  # noqa: E402
from psvs_sim.perception.pipeline import estimate_from_pixels  # noqa: E402
from psvs_sim.sim.sensing import DEFAULT_CENTROID_SIGMA_PX, ImageSensor, TobPoseCache  # noqa: E402


@pytest.fixture(scope="module")
def goal():
    """The paradigm-1 world with the arm at its start and the TOB in view."""
    s = paradigm1_setup("fast", noise=False)
    s.loop.reset(s.q0, s.T_world_tob, 0)
    return s


def _exact(world):
    """The checked projection of the LED centres (second path: true_T_cam_tob, project_pinhole)."""
    return project_pinhole(world.config, transform_points(true_T_cam_tob(world), world.target.led_positions()))


def test_fast_sensor_pixels_are_the_exact_projection_plus_the_generators_draws(goal):
    w = goal.world
    exact = _exact(w)
    assert exact.visible.all()
    rng = np.random.default_rng(0)
    quiet = FastSensor(w.config, w.target, rng, sigma_px=0.0)
    state = rng.bit_generator.state
    np.testing.assert_allclose(quiet.pixels(w), exact.uv, atol=1e-9)
    # noise off, the run's shared generator is not drawn from (the other draws stay those of the run)
    assert rng.bit_generator.state == state
    noisy = FastSensor(w.config, w.target, np.random.default_rng(11), sigma_px=0.3)
    assert noisy.sigma_px == 0.3
    draws = np.random.default_rng(11)
    for _ in range(3):  # the draws are the given generator's, in order, shaped [view, LED, axis]
        np.testing.assert_allclose(noisy.pixels(w), exact.uv + draws.normal(0.0, 0.3, (2, 3, 2)), atol=1e-9)


def test_fast_sensor_noise_has_the_configured_spread(goal):
    w = goal.world
    sensor = FastSensor(w.config, w.target, np.random.default_rng(2), sigma_px=0.2)
    err = np.array([sensor.pixels(w) for _ in range(400)]) - _exact(w).uv
    n = err.size  # 4800 draws: standard errors 0.2 / sqrt(n) of the mean, 0.2 / sqrt(2 n) of the std
    assert abs(err.mean()) < 4 * 0.2 / np.sqrt(n)
    assert err.std() == pytest.approx(0.2, abs=4 * 0.2 / np.sqrt(2 * n))
    default = FastSensor(w.config, w.target, np.random.default_rng(2))
    assert default.sigma_px == DEFAULT_CENTROID_SIGMA_PX == 0.01


def test_fast_sensor_drops_leds_off_the_sensor_and_hidden_ones(goal):
    w = goal.world
    sensor = FastSensor(w.config, w.target, np.random.default_rng(0), sigma_px=0.0)
    mask = np.zeros((2, 3), dtype=bool)
    mask[1, 2] = mask[0, 0] = True
    sensor.hide(mask)
    uv = sensor.pixels(w)
    assert np.isnan(uv[mask]).all() and np.isfinite(uv[~mask]).all()
    for off in (None, np.zeros((2, 3), dtype=bool)):  # nothing hidden
        sensor.hide(mask)
        sensor.hide(off)
        assert sensor.hidden is None and np.isfinite(sensor.pixels(w)).all()
    sensor.hide(mask)
    sensor.measure(w)
    sensor.reset()
    assert sensor.hidden is None and sensor.last_pixels is None
    # the TOB moved sideways until some LEDs leave a view: those, and only those, are NaN
    T_tob = w.T_world_tob.copy()
    try:
        w.set_tob_pose(make_pose(T_tob[:3, :3], T_tob[:3, 3] + w.T_world_cam()[:3, 0] * 0.08))  # the apex off the left view
        exact = _exact(w)
        assert not exact.visible.all() and exact.visible.any()
        uv = sensor.pixels(w)
        assert (np.isnan(uv).any(axis=-1) == ~exact.visible).all()
    finally:
        w.set_tob_pose(T_tob)


def test_fast_sensor_measures_with_the_belief_and_a_floor_on_the_matching_sigma(goal):
    w = goal.world
    belief = dataclasses.replace(w.config, baseline_m=w.config.baseline_m * 1.01)
    calls = []

    def spy(config, pixels, sigma_px, target):
        calls.append((config, pixels, sigma_px, target))
        return estimate_from_pixels(config, pixels, sigma_px, target)

    for sigma, used in ((0.0, 0.05), (0.01, 0.05), (0.2, 0.2)):
        sensor = FastSensor(w.config, w.target, np.random.default_rng(0), sigma_px=sigma, belief=belief)
        sensor._perceive = spy
        res = sensor.measure(w)
        config, pixels, s, target = calls[-1]
        assert config is belief and target is w.target and s == used
        assert pixels is sensor.last_pixels
        assert res.status == "found"
    truth = FastSensor(w.config, w.target, np.random.default_rng(0), sigma_px=0.0)
    assert truth.belief is w.config
    # the believed 1 % longer baseline: the pose is that of the believed PSVS on the true PSVS's
    # exact pixels (the checked projection), measurably off the truth
    z_true = true_T_cam_tob(w)[2, 3]
    z_belief = FastSensor(w.config, w.target, np.random.default_rng(0), 0.0, belief).measure(w).T_cam_tob[2, 3]
    second = estimate_from_pixels(belief, _exact(w).uv, 0.05, w.target).T_cam_tob[2, 3]
    assert truth.measure(w).T_cam_tob[2, 3] == pytest.approx(z_true, abs=1e-6)
    assert z_belief == pytest.approx(second, abs=1e-9) and abs(z_belief - z_true) > 1e-3


class _Counter:
    def __init__(self):
        self.n = 0

    def __call__(self, T):
        self.n += 1
        return T.copy()


def test_tob_pose_cache_derives_again_only_when_the_tob_moves(goal):
    w = goal.world
    T = w.T_world_tob.copy()
    derive = _Counter()
    cache = TobPoseCache(derive)
    try:
        np.testing.assert_array_equal(cache(w), T)
        cache(w)
        w.set_joint_state(goal.q0 + 0.01)  # the arm moves, the TOB does not
        cache(w)
        assert derive.n == 1
        w.set_tob_pose(make_pose(T[:3, :3], T[:3, 3] + [0.001, 0, 0]))  # a translation
        np.testing.assert_allclose(cache(w)[:3, 3], T[:3, 3] + [0.001, 0, 0])
        assert derive.n == 2
        w.set_tob_pose(make_pose(rot_z(0.01) @ T[:3, :3], T[:3, 3] + [0.001, 0, 0]))  # a rotation only
        cache(w)
        assert derive.n == 3
    finally:
        w.set_tob_pose(T)
        w.set_joint_state(goal.q0)  # keeps the TOB and updates the kinematics


def test_image_sensor_hides_an_led_from_both_views_or_refuses():
    w = paradigm1_setup("fast", noise=False).world
    sensor = ImageSensor(w.config, w.target, np.random.default_rng(0))
    assert sensor.belief is w.config
    both = np.array([[False, True, False], [False, True, False]])
    sensor.hide(both)
    np.testing.assert_array_equal(sensor.hidden, [False, True, False])
    for off in (None, np.zeros((2, 3), dtype=bool)):
        sensor.hide(both)
        sensor.hide(off)
        assert sensor.hidden is None
    for one_view in ([[True, False, False], [False, False, False]], [[False, False, False], [False, False, True]]):
        with pytest.raises(InvalidInputError, match="both views only"):
            sensor.hide(np.array(one_view))
    sensor.hide(both)
    sensor.reset()
    assert sensor.hidden is None


def test_image_sensor_renders_through_a_dimmed_model_and_hides_leds_by_transparency(goal):
    """The rendered path against the exact projection (the fast path's truth): with nothing
    hidden the tracker finds the six centroids within 0.2 px of it (the docstring above: up to
    0.07 px of plate-pinhole offset plus about 0.01 px rms of rendering offset, noise off);
    the apex hidden, it is not found, and it comes back when unhidden."""
    from psvs_sim.sensor.exposure import LIT_SCENE_GAIN
    from psvs_sim.sensor.effects import SensorEffects

    w = goal.world
    w.set_joint_state(goal.q0)  # the rendered scene is the state after mj_forward
    quiet = SensorEffects(read_noise_dn=0.0, electrons_per_dn=None, ambient_dn=0.0)
    sensor = ImageSensor(w.config, w.target, np.random.default_rng(0), effects=quiet)
    try:
        # the untouched model's image (a sensor that never set an LED's transparency) and, by hand,
        # the same model with the apex's alpha 0: what measure must render with nothing hidden
        # and with the apex hidden
        by_hand = ImageSensor(w.config, w.target, np.random.default_rng(0), effects=quiet)
        untouched = by_hand.render(w).copy()
        apex = mujoco.mj_name2id(by_hand.camera(w).model, mujoco.mjtObj.mjOBJ_GEOM, "tob_led0")
        by_hand.camera(w).model.geom_rgba[apex, 3] = 0.0
        apex_hidden = by_hand.render(w).copy()
        by_hand.close()
        cam = sensor.camera(w)
        assert sensor.camera(w) is cam and cam.effects is quiet and cam.rgb is False and cam.model is not w.model
        np.testing.assert_allclose(cam.model.light_diffuse, w.model.light_diffuse * LIT_SCENE_GAIN)
        exact = _exact(w).uv
        res = sensor.measure(w)
        assert res.status == "found" and sensor.last_image.shape == (w.config.height_px, w.config.width_px)
        np.testing.assert_array_equal(sensor.last_image, untouched)
        np.testing.assert_allclose(res.uv_left, exact[0], atol=0.03)
        np.testing.assert_allclose(res.uv_right, exact[1], atol=0.17)
        sensor.hide(np.array([[True, False, False]] * 2))
        res = sensor.measure(w)
        assert res.status != "found" and np.isnan(res.uv_left[0]).all()
        np.testing.assert_array_equal(sensor.last_image, apex_hidden)
        assert not np.array_equal(apex_hidden, untouched)
        sensor.hide(None)
        assert sensor.measure(w).status == "found"
        np.testing.assert_array_equal(sensor.last_image, untouched)
        tracker = sensor._tracker
        assert tracker.last is not None
        sensor.reset()  # a new episode: the tracker forgets its last frame and region of interest
        assert sensor._tracker is tracker and tracker.last is None and tracker.roi is None
        sensor.close()
        assert sensor._camera is None
    finally:
        sensor.close()
    lit = ImageSensor(w.config, w.target, np.random.default_rng(0), rgb=True, lit_scene_gain=0.5)
    cam = lit.camera(w)
    assert cam.rgb is True and cam.effects == SensorEffects()
    np.testing.assert_allclose(cam.model.light_diffuse, w.model.light_diffuse * 0.5)
    other = paradigm1_setup("fast", noise=False).world  # another world: another camera for its model
    assert lit.camera(other) is not cam and lit.camera(other).model is not cam.model
    lit.close()
