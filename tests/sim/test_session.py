"""The runnable scenario (:mod:`psvs_sim.sim.session`) against its documented rules: a random
start is the goal camera pose displaced by the draws of the stated box and keeps every stated
constraint (checked with a finite-difference Jacobian and the pinhole projection of the LEDs
from the arm's forward kinematics), the fixed starts are the scenario's, the sensor and the
resolver get the scenario's noise and belief, and the errors name the field at fault."""

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim.control.dls import manipulability
from psvs_sim.errors import ConfigError, UnreachableError
from psvs_sim.geometry import invert_pose, make_pose, rotation_from_theta_u, state_to_pose
from psvs_sim.optics.projection import project_pinhole
from psvs_sim.robot import load_limits, solve_ik
from psvs_sim.scenario import load_scenario
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sim.session import MAX_START_DRAWS, Session, build_session
from psvs_sim.sim.sensing import FastSensor, ImageSensor

RANDOM = {"kind": "random", "translation_mm": [80.0, 80.0, 120.0], "rotation_deg": 8.0}
# measured over 200 unconstrained draws of that box: the manipulability's median 0.31, the
# joints' least margin's quartile 0.31 rad, the LEDs' least distance to each image edge's
# quartile 58 to 89 px; these bounds reject a part of the draws on each constraint
STRICT = {**RANDOM, "min_manipulability": 0.3, "view_margin_px": 60.0, "joint_margin_rad": 0.3}


def _session(start=None, name="paradigm1_random", build=None, **fields):
    return build_session(load_scenario(name, **({"start": start} if start else {}), **fields), **(build or {}))


@pytest.fixture(scope="module")
def strict():
    s = _session(STRICT)
    yield s
    s.close()


def _camera(s, q):
    return s.kin.forward(q, "flange") @ s.true_config.T_flange_cam


def _displacement(s, q):
    """(translation m, theta*u rad) of the camera at q in the frame of its goal pose."""
    d = invert_pose(s.T_world_flange_goal @ s.true_config.T_flange_cam) @ _camera(s, q)
    return d[:3, 3], Rotation.from_matrix(d[:3, :3]).as_rotvec()


def _fd_manipulability(s, q, h=1e-6):
    """|det J| of the camera's 6x6 Jacobian by central differences of the forward kinematics
    (the same for any reference point and frame of the twist: those change J by factors of
    determinant 1)."""
    J = np.zeros((6, 6))
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        Tp, Tm = _camera(s, q + dq), _camera(s, q - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        J[3:, i] = Rotation.from_matrix(Tp[:3, :3] @ Tm[:3, :3].T).as_rotvec() / (2 * h)
    return abs(np.linalg.det(J))


@pytest.mark.parametrize("seed", [0, 5, 11])
def test_a_random_start_is_the_goal_camera_displaced_by_the_first_draws(seed):
    """A box so small that the first draw passes every check: the camera sits at the goal pose
    displaced by uniform(-1, 1, 3) * translation and then uniform(-1, 1, 3) * rotation, in mm
    and degrees, in its own frame; the start used six draws of the generator."""
    s = _session({**RANDOM, "translation_mm": [1.0, 2.0, 3.0], "rotation_deg": 0.5, "min_manipulability": 0.2,
                  "view_margin_px": 30.0, "joint_margin_rad": 0.05})
    rng, ref = np.random.default_rng(seed), np.random.default_rng(seed)
    q = s.random_start(rng)
    dt, dr = _displacement(s, q)
    # the start IK solves to 2.4e-10 m and 3.4e-11 rad (measured)
    np.testing.assert_allclose(dt, ref.uniform(-1, 1, 3) * [1e-3, 2e-3, 3e-3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(dr, ref.uniform(-1, 1, 3) * np.radians(0.5), rtol=0, atol=1e-9)
    assert rng.uniform() == ref.uniform()
    np.testing.assert_array_equal(s.start_q(np.random.default_rng(seed)), q)  # a random start's start_q
    s.close()


def test_random_starts_keep_every_constraint_of_the_scenario_start(strict):
    s = strict
    cfg, leds, lim = s.true_config, s.world.target.led_positions(), load_limits("puma761")
    rng = np.random.default_rng(1)
    for _ in range(40):
        q = s.random_start(rng)
        dt, dr = _displacement(s, q)
        assert np.all(np.abs(dt) <= np.array([0.080, 0.080, 0.120]) + 1e-9)
        assert np.all(np.abs(dr) <= np.radians(8.0) + 1e-9)
        assert np.min(np.minimum(q - lim.lower, lim.upper - q)) > 0.3
        assert _fd_manipulability(s, q) >= 0.3 * (1 - 1e-6)  # central differences: error ~h^2
        T_cam_tob = invert_pose(_camera(s, q)) @ s.T_world_tob
        proj = project_pinhole(cfg, leds @ T_cam_tob[:3, :3].T + T_cam_tob[:3, 3])
        u, v = proj.uv[..., 0], proj.uv[..., 1]
        assert np.all(proj.visible)
        assert u.min() > 60 and u.max() < cfg.width_px - 1 - 60 and v.min() > 60 and v.max() < cfg.height_px - 1 - 60


def test_no_random_start_after_the_last_draw_names_the_scenario(strict):
    s = _session({**STRICT, "min_manipulability": 1e9})  # above any 6-joint arm's
    rng = np.random.default_rng(2)
    with pytest.raises(UnreachableError, match=f"'paradigm1_random': no random start .* in {MAX_START_DRAWS} draws"):
        s.random_start(rng)
    ref = np.random.default_rng(2)
    ref.uniform(size=6 * 1000)  # six draws per try, 1000 tries
    assert MAX_START_DRAWS == 1000 and rng.uniform() == ref.uniform()
    s.close()


def test_fixed_starts_are_the_scenarios():
    state = _session(name="paradigm1")  # the paper's start, a flange state
    scn = state.scenario
    np.testing.assert_allclose(state.kin.forward(state.q0, "flange"), state_to_pose(scn.start.flange_state_mm_deg),
                               atol=1e-9)
    assert state.initial_ik.success and state.start_q(None) is state.q0
    np.testing.assert_allclose(state.kin.forward(state.q_goal, "flange"), scn.T_world_flange_goal, atol=1e-9)
    state.close()
    q = [0.1, -0.5, 0.4, 0.2, -0.3, 0.6]
    joints = _session({"kind": "joints", "q_rad": q}, name="paradigm1")
    np.testing.assert_array_equal(joints.q0, q)
    assert joints.initial_ik is None
    # the goal's IK starts from the start's joints: from these it lands on another branch
    # (q1 -1.85 rad) than an unseeded solve (q1 1.63 rad)
    T_goal = joints.scenario.T_world_flange_goal
    np.testing.assert_array_equal(joints.q_goal, solve_ik(joints.kin, T_goal, q0=np.array(q)).q)
    assert abs(joints.q_goal[0] - solve_ik(joints.kin, T_goal).q[0]) > 3.0
    joints.close()
    goal = _session({"kind": "".join(["go", "al"])}, name="paradigm1")  # a kind read at run time
    np.testing.assert_array_equal(goal.q0, goal.q_goal)
    assert goal.initial_ik.success
    np.testing.assert_allclose(goal.kin.forward(goal.q0, "flange"), goal.scenario.T_world_flange_goal, atol=1e-9)
    goal.close()


def test_a_random_start_has_no_fixed_joints(strict):
    assert strict.q0 is None and strict.initial_ik is None
    np.testing.assert_array_equal(strict.q_goal, solve_ik(strict.kin, strict.scenario.T_world_flange_goal).q)
    # the generator and the figure sensor stay out of the session's repr
    assert "rng=" not in repr(strict) and "_figure_sensor=" not in repr(strict) and "q_goal=" in repr(strict)
    np.testing.assert_allclose(strict.kin.forward(strict.q_goal, "flange"), strict.scenario.T_world_flange_goal,
                               atol=1e-9)


def test_reset_puts_the_arm_at_rest_at_q0_and_the_clock_at_zero(strict):
    q = strict.q_goal
    strict.reset(q + 0.05, 3)
    strict.loop.run_cycle()
    assert strict.loop.time > 0 and np.any(strict.world.qd != 0)
    strict.reset(q, 4)
    w = strict.world
    np.testing.assert_array_equal(w.data.qpos[w.qpos_adr], q)
    np.testing.assert_array_equal(w.data.qvel[w.dof_adr], 0.0)
    assert strict.loop.time == 0.0
    np.testing.assert_allclose(w.T_world_tob, strict.T_world_tob, atol=1e-12)


@pytest.mark.parametrize("noise", [True, False])
def test_the_fast_sensor_gets_the_scenarios_noise_and_belief(noise):
    s = _session(name="miscalibrated", sensor={"mode": "fast", "noise": noise, "centroid_sigma_px": 0.04})
    assert isinstance(s.sensor, FastSensor) and s.sensor.sigma_px == (0.04 if noise else 0.0)
    belief, true = s.scenario.belief_config(), s.scenario.true_config()
    assert s.sensor.belief == belief and s.sensor.config == true and belief != true
    # the resolver moves the believed camera: its pose at q is the flange's times the believed hand-eye
    q = s.q_goal
    np.testing.assert_allclose(s.resolver.camera_pose_and_jacobian(q)[0],
                               s.kin.forward(q, "flange") @ belief.T_flange_cam, atol=1e-12)
    assert s.loop.sensor is s.sensor and s.loop.rng is s.rng is s.sensor.rng
    s.close()


def test_the_image_sensor_and_a_figure_leave_the_noise_draws_alone():
    fast = _session(name="paradigm1")
    fast.reset(fast.q0, 0)
    before = fast.rng.bit_generator.state
    img = fast.complex_image()
    assert img.shape == (fast.true_config.height_px, fast.true_config.width_px)
    assert img.max() > 80 and fast.rng.bit_generator.state == before  # the LEDs lit; the run's draws untouched
    assert fast.complex_image() is not img and fast._figure_sensor is not None
    # the figure is the first frame of the default rendered sensor seeded 0: the same in every session
    reference = ImageSensor(fast.world.config, fast.world.target, np.random.default_rng(0))
    np.testing.assert_array_equal(img, reference.render(fast.world))
    reference.close()
    fast.close()
    image = _session(name="paradigm1", sensor={"mode": "image", "noise": False})
    image.reset(image.q0, 0)
    # the session's own noiseless sensor (no ambient level), not a figure sensor with the default effects
    noiseless = image.complex_image()
    assert noiseless.max() > 80 and np.median(noiseless) == 0 < np.median(img)
    assert image._figure_sensor is None
    image.close()


def test_the_image_sensor_gets_the_scenarios_effects_belief_and_colour():
    image = _session(name="miscalibrated", sensor={"mode": "image", "noise": False}, build={"rgb_images": True})
    assert isinstance(image.sensor, ImageSensor) and image.sensor.effects.is_noiseless and image.sensor.rgb
    assert image.sensor.belief == image.scenario.belief_config() != image.sensor.config
    image.close()
    noisy = _session(name="paradigm1", sensor={"mode": "image", "noise": True})
    assert noisy.sensor.effects == SensorEffects() and not noisy.sensor.rgb
    noisy.close()


def test_hooks_run_in_order_motion_occlusions_then_the_tasks():
    class Task:
        pass

    class Motion:
        def reset(self, seed):
            pass

        def pose(self, t):
            return np.eye(4)

    task, motion = Task(), Motion()
    occluded = {"occlusions": [{"led": 0, "view": "left", "start_s": 0, "end_s": 1}]}
    s = _session(name="paradigm1", build={"motion": motion, "hooks": (task,)}, disturbances={**occluded,
                                                                                "frame_dropout_probability": 0.2})
    kinds = [type(h).__name__ for h in s.loop.hooks]
    assert kinds == ["MovingTarget", "Occlusions", "Task"] and s.loop.hooks[0].motion is motion
    assert s.loop.hooks[2] is task and s.loop.dropout == 0.2
    s.close()
    slow = _session(name="paradigm1", timing={"control_dt_s": 0.042})
    assert slow.loop.timing == slow.scenario.timing and slow.loop.timing.control_dt == 0.042
    slow.close()
    plain = _session(name="paradigm1")
    assert plain.loop.hooks == () and plain.loop.dropout == 0.0 and plain.loop.track_peaks  # by default
    plain.close()


def test_fields_go_to_the_session_class():
    class Tagged(Session):
        def __init__(self, tag=None, **kw):
            super().__init__(**kw)
            self.tag = tag

    s = build_session(load_scenario("paradigm1"), session_class=Tagged, tag="x", track_peaks=False)
    assert isinstance(s, Tagged) and s.tag == "x" and s.loop.track_peaks is False
    s.close()


# the first LED missed, views before LEDs: -100 mm loses the right view's three, -200 mm all but
# the left view's LED 0 (found by projecting the goal's LEDs for x in -300..300 mm)
@pytest.mark.parametrize("x_mm, led, view", [(-100, 0, "right"), (-200, 1, "left")])
def test_a_goal_outside_a_view_names_the_led_and_the_view(x_mm, led, view):
    with pytest.raises(ConfigError, match=f"LED {led} is outside the {view} view"):
        _session(name="paradigm1", goal={"T_cam_tob_mm_deg": [x_mm, 0, 550, 0, 0, 0]})


def test_the_tasks_objects_are_in_the_world():
    s = _session(name="paradigm1", build={"extras": lambda spec: spec.worldbody.add_body(name="task_marker",
                                                                                          pos=[0.6, 0, 0.3])})
    assert mujoco.mj_name2id(s.world.model, mujoco.mjtObj.mjOBJ_BODY, "task_marker") >= 0
    s.close()


def test_a_goal_with_the_leds_in_the_camera_plane_is_behind_it():
    """The target's LEDs lie in its z = 0 plane: at the goal z = 0 they are at depth 0 exactly."""
    with pytest.raises(ConfigError, match="puts the target behind the camera"):
        _session(name="paradigm1", goal={"T_cam_tob_mm_deg": [0, 0, 0, 0, 0, 0]})


@pytest.mark.parametrize("kind", ["operator", "".join(["oper", "ator"])])  # also a string made at run time
def test_an_operator_motion_needs_the_teach_layers_motion(kind):
    with pytest.raises(ConfigError, match="target_motion 'operator' is the teach layer's"):
        _session(name="paradigm1", disturbances={"target_motion": {"kind": kind, "shape": "circle"}})


def test_a_scenario_motion_that_sorts_after_operator_moves_the_target():
    s = _session(name="paradigm1", disturbances={"target_motion": {"kind": "random_walk", "sigma_mm_per_sqrt_s": 1.0}})
    assert [type(h).__name__ for h in s.loop.hooks] == ["MovingTarget"]
    s.close()


def test_build_session_takes_its_options_by_keyword_only():
    scn = load_scenario("paradigm1")
    with pytest.raises(TypeError):
        build_session(scn, None)
    s = build_session(scenario=scn)  # the scenario by name too
    s.close()


def test_a_new_session_draws_as_a_reset_with_seed_0_leaves_it():
    """Reproducible before any reset too (a figure, a first measurement): the generator the
    sensor shares starts where reset(q, 0) puts it."""
    s = _session(name="paradigm1")
    assert s.rng.bit_generator.state == np.random.default_rng(0).bit_generator.state
    assert s.sensor.rng is s.rng
    s.close()


def test_the_rendered_sensor_takes_an_occlusion_from_both_views_given_at_run_time():
    both = "".join(["bo", "th"])
    s = _session(name="paradigm1", sensor={"mode": "image"},
                 disturbances={"occlusions": [{"led": 0, "view": both, "start_s": 0, "end_s": 1}]})
    assert isinstance(s.sensor, ImageSensor) and type(s.loop.hooks[0]).__name__ == "Occlusions"
    s.close()


# the goal moved so that the LEDs sit 13 px from the right edge (x +30 mm: the left view's apex
# at u 627 px), 23 px from the bottom (y +50 mm: v 457 px), 23 px from the left (x -40 mm: the
# right view's at u 23 px) or 22 px from the top (y -50 mm) of the 640 x 480 image
@pytest.mark.parametrize("axis, far, offset_mm", [(0, True, [30.0, 0.0]), (1, True, [0.0, 50.0]),
                                                  (0, False, [-40.0, 0.0]), (1, False, [0.0, -50.0])])
def test_a_random_start_keeps_the_view_margin_to_the_pixel(axis, far, offset_mm):
    """The view margin set so that the first draw's outermost LED is 0.5 px outside, exactly on
    or 0.5 px inside the last allowed pixel (``margin`` from the near edges, ``size - 1 -
    margin`` from the far ones): the first two refuse that draw (a later one is the start), the
    third takes it."""
    start = {**RANDOM, "translation_mm": [1.0, 1.0, 1.0], "rotation_deg": 0.2, "min_manipulability": 0.2,
             "view_margin_px": 0.0, "joint_margin_rad": 0.05}
    goal = {"T_cam_tob_mm_deg": [*offset_mm, 550.0, 0.0, 0.0, 0.0]}
    s = _session(start, name="paradigm1", goal=goal)
    cfg, leds, T_world_tob = s.true_config, s.world.target.led_positions(), s.T_world_tob
    size = (cfg.width_px, cfg.height_px)[axis]

    def inside_by(T_cam):
        """The distance (px) of the outermost LED from the edge's last allowed pixel at margin 0."""
        T_cam_tob = invert_pose(T_cam) @ T_world_tob
        uv = project_pinhole(cfg, leds @ T_cam_tob[:3, :3].T + T_cam_tob[:3, 3]).uv[..., axis]
        return size - 1 - uv.max() if far else uv.min()

    # the first draw's camera, computed as the session does to the last bit (the package's
    # theta*u rotation; the displacement itself is checked against SciPy's above)
    ref = np.random.default_rng(7)
    dt, dr = ref.uniform(-1, 1, 3) * np.array([1.0, 1.0, 1.0]) / 1e3, ref.uniform(-1, 1, 3) * np.radians(0.2)
    T_first = s.T_world_flange_goal @ cfg.T_flange_cam @ make_pose(rotation_from_theta_u(dr), dt)
    on = inside_by(T_first)
    s.close()
    assert 10 < on < 30  # the other edges are over 100 px away
    if far:  # exact in doubles: the session's bound size - 1 - margin is the LED's coordinate
        T_cam_tob = invert_pose(T_first) @ T_world_tob
        assert size - 1 - on == project_pinhole(cfg, leds @ T_cam_tob[:3, :3].T + T_cam_tob[:3, 3]).uv[..., axis].max()
    for margin, taken in ((on + 0.5, False), (on, False), (on - 0.5, True)):
        s = _session({**start, "view_margin_px": margin}, name="paradigm1", goal=goal)
        rng = np.random.default_rng(7)
        q = s.random_start(rng)
        assert (rng.uniform() == np.random.default_rng(7).uniform(size=7)[-1]) == taken, margin
        assert inside_by(_camera(s, q)) > margin
        s.close()


def test_the_joint_margin_is_strict_and_the_manipulability_bound_inclusive():
    """The bounds set, to the last bit, to the first draw's own least joint margin and
    manipulability (as the session computes them: the limits' margin, Yoshikawa's measure of the
    resolver's Jacobian): "joint_margin_rad inside" refuses that draw, "at least
    min_manipulability" takes it."""
    loose = {**RANDOM, "translation_mm": [1.0, 2.0, 3.0], "rotation_deg": 0.5, "min_manipulability": 0.0,
             "view_margin_px": 30.0, "joint_margin_rad": 0.0}
    s = _session(loose)
    q = s.random_start(np.random.default_rng(3))
    margin = float(s.limits.margin(q).min())
    m = manipulability(s.resolver.camera_pose_and_jacobian(q)[1])
    s.close()
    # 0.05 rad or 0.05 above the draw's: above every draw of this 3 mm, 0.5 deg box (measured over
    # 200 draws: the margin spans 0.031 rad, the manipulability 0.0077), so no start at all
    for bounds in ({"joint_margin_rad": margin + 0.05}, {"min_manipulability": m + 0.05}):
        s = _session({**loose, **bounds})
        with pytest.raises(UnreachableError, match="no random start"):
            s.random_start(np.random.default_rng(3))
        s.close()
    for bounds, first in (({"joint_margin_rad": margin}, False), ({"min_manipulability": m}, True)):
        s = _session({**loose, **bounds})
        rng, ref = np.random.default_rng(3), np.random.default_rng(3)
        ref.uniform(size=6)
        q_bound = s.random_start(rng)
        assert (rng.uniform() == ref.uniform()) == first and np.array_equal(q_bound, q) == first, bounds
        s.close()
