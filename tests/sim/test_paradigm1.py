import time

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim.geometry import invert_pose, make_pose, pose_to_state, state_to_pose, transform_points
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.scenario import Timing, load_scenario
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sim.sensing import ImageSensor
from psvs_sim.sim.servo import (LOG_COLUMNS, PAPER_FINAL_STATE, PAPER_INITIAL_STATE, T_CAM_TOB_DESIRED,
                                paradigm1_hand_eye, paradigm1_setup, run_servo, servo_setup)


def test_hand_eye_centres_the_tob_at_the_initial_state():
    T_fc = paradigm1_hand_eye(make_pose(t=[0.0, 0.0, 0.1]))
    T0, T1 = state_to_pose(PAPER_INITIAL_STATE), state_to_pose(PAPER_FINAL_STATE)
    T_world_tob = T1 @ T_fc @ T_CAM_TOB_DESIRED
    p = transform_points(invert_pose(T0 @ T_fc) @ T_world_tob, np.zeros(3))
    np.testing.assert_allclose(p[:2] / p[2], 0.0, atol=1e-9)
    np.testing.assert_allclose(T_fc[:3, 3], [0.0, 0.0, 0.1])


@pytest.mark.parametrize("noise, tol_mm, tol_deg", [(False, 0.1, 0.05), (True, 0.5, 0.2)])
def test_paradigm1_converges_within_limits(noise, tol_mm, tol_deg):
    setup = paradigm1_setup("fast", noise=noise)
    run = run_servo(setup, duration_s=15.0, tol_mm=tol_mm, tol_deg=tol_deg, progress=False, images=False)
    s = run.summary
    np.testing.assert_allclose(s["initial_state"], PAPER_INITIAL_STATE, atol=1e-4)
    assert s["converged"]
    assert s["final_position_error_mm"] < tol_mm
    assert s["final_orientation_error_deg"] < tol_deg
    assert s["max_joint_velocity_ratio"] <= 1.0
    assert s["max_joint_acceleration_ratio"] <= 1.0
    assert s["lost_cycles"] == 0
    np.testing.assert_allclose(s["final_state"][:3], PAPER_FINAL_STATE[:3], atol=tol_mm)


@pytest.fixture(scope="module")
def noiseless_run():
    setup = paradigm1_setup("fast", noise=False)
    run = run_servo(setup, duration_s=15.0, tol_mm=0.1, tol_deg=0.05, settle_s=1.0, progress=False, images=True)
    yield setup, run
    setup.close()


def test_the_log_rows_are_the_cycles_states_and_commands(noiseless_run):
    setup, run = noiseless_run
    c, n = run.column, len(run.rows)
    assert all(len(r) == len(LOG_COLUMNS) for r in run.rows)
    np.testing.assert_array_equal(c("cycle"), np.arange(n))
    np.testing.assert_allclose(c("time_s"), np.arange(n) * 0.028, rtol=1e-12, atol=1e-12)
    assert {r[LOG_COLUMNS.index("status")] for r in run.rows} == {"found"}
    # the flange twist (base axes) against central differences of the logged flange positions:
    # measured 0.079 mm/s at most (the trapezium rule over a jerk-limited cycle), 23 mm/s peak
    for a in "xyz":
        p, v = c(f"{a}_mm"), c(f"v{a}_mm_s")
        assert np.max(np.abs(np.diff(p) / 0.028 - (v[1:] + v[:-1]) / 2)) < 0.25
        assert np.max(np.abs(v)) > 1.0  # the arm did move along every axis
    # the true errors against the logged state and the scenario's goal state
    goal = np.array(setup.scenario.goal_flange_state_mm_deg)
    xyz = np.stack([c("x_mm"), c("y_mm"), c("z_mm")], 1)
    np.testing.assert_allclose(c("true_pos_err_mm"), np.linalg.norm(xyz - goal[:3], axis=1), rtol=1e-9, atol=1e-9)
    # the commanded camera twist: the PBVS law -gain (R^T t, theta*u) of the logged error
    # (t, theta*u), R = exp(theta*u), gain 1, scaled as a whole to the 50 mm/s and 0.05 rad/s
    # limits; the last row ends the run before any command
    e = np.stack([c(f"est_err_t{a}_mm") for a in "xyz"] + [c(f"est_err_r{a}_deg") for a in "xyz"], 1)
    tw = np.stack([c(f"cam_v{a}_mm_s") for a in "xyz"] + [c(f"cam_w{a}_deg_s") for a in "xyz"], 1)
    lim = np.r_[[50.0] * 3, [np.degrees(0.05)] * 3]
    peaks = []
    for k in range(n - 1):
        R = Rotation.from_rotvec(np.radians(e[k, 3:])).as_matrix()
        law = -np.r_[R.T @ e[k, :3], e[k, 3:]]
        peaks.append(np.max(np.abs(law) / lim))
        np.testing.assert_allclose(tw[k], law / max(peaks[-1], 1.0), rtol=1e-9, atol=1e-12)
    assert peaks[0] > 1 > peaks[-1] and np.all(tw[-1] == 0.0)  # saturated at the start, not at the end
    w = setup.world
    np.testing.assert_array_equal(run.rows[-1][-12:-6], w.data.qpos[w.qpos_adr])
    np.testing.assert_array_equal(run.rows[-1][-6:], w.data.qvel[w.dof_adr])


def test_convergence_is_the_time_it_stays_inside_and_the_run_stops_after_settle_s(noiseless_run):
    setup, run = noiseless_run
    s, c = run.summary, run.column
    inside = (c("true_pos_err_mm") < 0.1) & (c("true_rot_err_deg") < 0.05)
    first = len(inside) - np.argmin(inside[::-1])  # the first row of the final run of insides
    t = c("time_s")
    assert inside[-1] and not inside[first - 1] and s["converged"]
    assert s["convergence_time_s"] == pytest.approx(t[first], abs=1e-12)
    assert t[-1] - t[first] == pytest.approx(1.0, abs=0.028 + 1e-9) and t[-1] - t[first] >= 1.0 - 1e-9
    assert s["cycles"] == len(run.rows) - 1 == s["frames_processed"] and s["sim_time_s"] == pytest.approx(t[-1])
    w = setup.world
    np.testing.assert_allclose(s["final_state"], pose_to_state(w.T_world_flange()), atol=1e-12)
    final = np.array(s["final_state"])
    assert s["final_position_error_mm"] == pytest.approx(
        np.linalg.norm(final[:3] - np.array(s["goal_state"])[:3]), rel=1e-9)
    assert s["final_orientation_error_deg"] == pytest.approx(c("true_rot_err_deg")[-1], rel=1e-12)
    # the start IK's error is the distance of the logged initial state to the paper's
    ik_mm = np.linalg.norm(np.array(s["initial_state"][:3]) - PAPER_INITIAL_STATE[:3])
    # (the states are in mm to about 1e-13 mm: 1e-4 of this 1e-9 mm distance)
    assert s["initial_ik_position_error_mm"] == pytest.approx(ik_mm, rel=3e-4, abs=1e-12)
    assert 0 <= s["initial_ik_orientation_error_deg"] < 1e-9
    assert (s["tolerance_mm"], s["tolerance_deg"], s["mode"], s["scenario"]) == (0.1, 0.05, "fast", "paradigm1")
    assert s["paper_initial_state"] == list(PAPER_INITIAL_STATE) and s["goal_state"] == list(PAPER_FINAL_STATE)
    assert s["timing"] == setup.scenario.timing.to_dict() and s["frames_dropped"] == 0 == s["lost_cycles"]
    np.testing.assert_array_equal(s["T_flange_cam"], setup.true_config.T_flange_cam)
    np.testing.assert_allclose(s["T_base_tob"], setup.T_world_tob, atol=1e-15)  # MuJoCo's mocap: an ulp off
    assert s["realtime_factor"] == pytest.approx(s["sim_time_s"] / s["wall_time_s"], rel=1e-12)
    assert 0 < s["max_joint_velocity_ratio"] <= 1 and 0 < s["max_joint_acceleration_ratio"] <= 1
    for img in (run.initial_image, run.final_image):
        assert img.shape == (480, 640) and img.max() > 80  # the LEDs lit
    assert not np.array_equal(run.initial_image, run.final_image)


def test_a_run_that_does_not_converge_ends_at_the_duration():
    setup = paradigm1_setup("fast", noise=False)
    run = run_servo(setup, duration_s=1.0, tol_mm=0.1, tol_deg=0.05, progress=False, images=False)
    s = run.summary
    assert len(run.rows) == 37 and s["cycles"] == 36  # round(1.0 / 0.028) cycles, a row before each and one after
    assert not s["converged"] and s["convergence_time_s"] is None
    assert run.initial_image is None and run.final_image is None
    # the last row's flange twist against MuJoCo's velocity of the flange body (world axes, at
    # its origin): equal to 4e-15 (measured), the arm moving at 40 mm/s
    w = setup.world
    mujoco.mj_forward(w.model, w.data)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(w.model, w.data, mujoco.mjtObj.mjOBJ_XBODY, w.mount_body, vel, 0)
    c = run.column
    np.testing.assert_allclose([c(f"v{a}_mm_s")[-1] for a in "xyz"], vel[3:] * 1e3, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose([c(f"w{a}_deg_s")[-1] for a in "xyz"], np.degrees(vel[:3]), rtol=1e-12, atol=1e-12)
    assert np.linalg.norm(vel[3:]) > 0.02
    setup.close()


def test_the_wall_time_is_the_runs_own():
    """A 0.1 s run (4 cycles, milliseconds of wall time): its wall time lies within the call's."""
    setup = paradigm1_setup("fast", noise=False)
    t0 = time.perf_counter()
    s = run_servo(setup, duration_s=0.1, progress=False, images=False).summary
    elapsed = time.perf_counter() - t0
    assert 0 < s["wall_time_s"] <= elapsed and s["realtime_factor"] == pytest.approx(0.112 / s["wall_time_s"])
    setup.close()


def test_a_run_inside_from_its_start_converges_at_0_and_stops_after_settle_s():
    setup = paradigm1_setup("fast", noise=False)
    run = run_servo(setup, tol_mm=1e4, tol_deg=180.0, settle_s=0.28, progress=False, images=False)
    assert run.summary["convergence_time_s"] == 0.0 and len(run.rows) == 11  # 0.28 s: 10 cycles
    setup.close()


def test_a_hidden_led_brakes_and_counts_lost_cycles_and_a_seed_draws_the_random_start():
    """occluded_apex: a random start, the apex LED hidden from both views from 1.0 to 1.5 s."""
    setup = servo_setup(load_scenario("occluded_apex"))
    run = run_servo(setup, duration_s=2.5, seed=4, progress=False, images=False)
    s, c = run.summary, run.column
    assert all(len(r) == len(LOG_COLUMNS) for r in run.rows)  # the lost rows' NaN estimates and zero twists too
    status = [r[LOG_COLUMNS.index("status")] for r in run.rows]
    lost = [k for k, st in enumerate(status[:-1]) if st != "found"]  # the last row commands nothing
    t = c("time_s")[lost]
    # frames exposed in [1.0, 1.5) s are seen 1/60 s late, in [1.017, 1.517): the cycles 37 to 54 of 28 ms
    assert s["lost_cycles"] == len(lost) == 18 and t[0] == pytest.approx(1.036) and t[-1] == pytest.approx(1.512)
    twist = np.stack([c(f"cam_{a}_{u}") for a, u in
                      [("vx", "mm_s"), ("vy", "mm_s"), ("vz", "mm_s"), ("wx", "deg_s"), ("wy", "deg_s"), ("wz", "deg_s")]], 1)
    assert np.all(twist[lost] == 0.0) and np.all(np.isnan(c("est_err_tx_mm")[lost]))
    assert np.all(twist[lost[0] - 1] != 0.0)  # servoing until then
    expected = setup.kin.forward(setup.random_start(np.random.default_rng(4)))
    np.testing.assert_allclose(s["initial_state"], pose_to_state(expected), atol=1e-9)
    assert s["initial_ik_position_error_mm"] is None and s["initial_ik_orientation_error_deg"] is None
    assert s["scenario"] == "occluded_apex" and not s["converged"]
    setup.close()


def test_paradigm1_setup_applies_its_arguments():
    timing, config = Timing(latency_s=0.05), PSVSConfig(baseline_m=0.12)
    setup = paradigm1_setup("image", noise=False, timing=timing, gain=0.7, config=config, rgb_images=True,
                            track_peaks=False)
    assert setup.loop.timing == timing and setup.true_config.baseline_m == 0.12 == setup.world.config.baseline_m
    assert setup.controller.gain == 0.7 and setup.controller.resolver is setup.resolver
    np.testing.assert_array_equal(setup.controller.desired, T_CAM_TOB_DESIRED)
    assert isinstance(setup.sensor, ImageSensor) and setup.sensor.rgb and setup.sensor.effects.is_noiseless
    assert setup.loop.track_peaks is False and setup.scenario.name == "paradigm1"
    setup.close()
    default = paradigm1_setup()
    assert default.controller.gain == 1.0 and default.loop.track_peaks and default.sensor.sigma_px > 0
    np.testing.assert_array_equal(default.controller.twist_limits, [0.05] * 6)
    default.close()


def test_the_paper_states_and_goal_are_the_bundled_scenarios():
    """The constants against the scenario file (the paper's Section VI-E states, 550 mm goal)."""
    scn = load_scenario("paradigm1")
    assert PAPER_INITIAL_STATE == tuple(scn.start.flange_state_mm_deg) == (25.125, 1050.125, 299.875, 160.005,
                                                                           0.003, 9.992)
    assert PAPER_FINAL_STATE == tuple(scn.goal_flange_state_mm_deg) == (125.0, 1126.5, 121.375, 162.971, 1.293, 0.405)
    np.testing.assert_array_equal(T_CAM_TOB_DESIRED, scn.T_cam_tob_desired)
    np.testing.assert_array_equal(T_CAM_TOB_DESIRED, make_pose(t=[0.0, 0.0, 0.550]))


def test_the_run_stops_on_the_first_row_settle_s_after_it_converged(noiseless_run):
    """settle_s equal, in doubles, to the time from the convergence to a row of the first run:
    the run ends on that row (the hold is "at least settle_s")."""
    _, first = noiseless_run
    t, tc = first.column("time_s"), first.summary["convergence_time_s"]
    k = int(np.searchsorted(t, tc)) + 10
    setup = paradigm1_setup("fast", noise=False)
    run = run_servo(setup, duration_s=15.0, tol_mm=0.1, tol_deg=0.05, settle_s=t[k] - tc, progress=False,
                    images=False)
    assert len(run.rows) == k + 1 and run.summary["convergence_time_s"] == tc
    setup.close()


def test_a_run_notes_when_the_target_is_lost_and_found_again(capsys):
    setup = servo_setup(load_scenario("occluded_apex"))
    run_servo(setup, duration_s=2.5, seed=4, progress=True, images=False)
    lines = capsys.readouterr().err.splitlines()
    # the rows 37 (1.036 s) to 54 lost (the hidden-LED test), found again on row 55 (1.540 s)
    assert [ln for ln in lines if "target" in ln] == ["servo: t =   1.04 s, target lost (partial), braking to rest",
                                                      "servo: t =   1.54 s, target found again, servoing"]
    assert "89/89 cycles" in lines[-1]  # round(2.5 / 0.028) cycles, the last one shown
    setup.close()


@pytest.mark.parametrize("column", ["true_pos_err_mm", "true_rot_err_deg"])
def test_inside_the_tolerance_is_strictly_below_it(noiseless_run, column):
    """The tolerance set to a row's logged error (the same double the run compares; both errors
    fall at every row of this run): that row is not inside, the next one is."""
    _, first = noiseless_run
    e, t = first.column(column), first.column("time_s")
    assert np.all(np.diff(e) < 0)
    tol = {"tol_mm": 1e3, "tol_deg": 180.0}
    tol["tol_mm" if column == "true_pos_err_mm" else "tol_deg"] = e[200]
    setup = paradigm1_setup("fast", noise=False)
    run = run_servo(setup, duration_s=15.0, settle_s=0.28, progress=False, images=False, **tol)
    assert run.summary["convergence_time_s"] == t[201] and len(run.rows) == 212  # 0.28 s: 10 cycles
    setup.close()


def test_run_servo_defaults():
    """Paradigm 1 without noise and every default: 0.5 mm and 0.2 deg held for 1 s, images, a
    progress bar; the clock's wall time bounded by the call's."""
    setup = paradigm1_setup("fast", noise=False)
    t0 = time.perf_counter()
    run = run_servo(setup)
    elapsed = time.perf_counter() - t0
    s, c = run.summary, run.column
    assert (s["tolerance_mm"], s["tolerance_deg"]) == (0.5, 0.2)
    inside = (c("true_pos_err_mm") < 0.5) & (c("true_rot_err_deg") < 0.2)
    first = len(inside) - np.argmin(inside[::-1])
    t = c("time_s")
    assert s["convergence_time_s"] == t[first] and 1.0 <= t[-1] - t[first] < 1.0 + 0.028
    assert run.initial_image is not None and run.final_image is not None
    assert 0 < s["wall_time_s"] <= elapsed
    # the final rotation error against SciPy's angle between the world flange and the goal
    R = setup.world.T_world_flange()[:3, :3].T @ setup.T_world_flange_goal[:3, :3]
    assert s["final_orientation_error_deg"] == pytest.approx(np.degrees(Rotation.from_matrix(R).magnitude()),
                                                             rel=1e-6, abs=1e-9)
    setup.close()


def test_run_servo_default_duration_and_seed():
    """occluded_apex never holds 0.1 um: the run lasts the default 20 s, round(20 / 0.028) cycles,
    from the random start of seed 0."""
    setup = servo_setup(load_scenario("occluded_apex"))
    run = run_servo(setup, tol_mm=1e-4, progress=False, images=False)
    s = run.summary
    assert len(run.rows) == 715 and s["cycles"] == 714 and not s["converged"]
    assert s["sim_time_s"] == pytest.approx(714 * 0.028) and all(v == 0.0 for v in run.rows[-1][
        LOG_COLUMNS.index("cam_vx_mm_s"):LOG_COLUMNS.index("cam_wz_deg_s") + 1])  # the last row: no command
    expected = setup.kin.forward(setup.random_start(np.random.default_rng(0)))
    np.testing.assert_allclose(run.summary["initial_state"], pose_to_state(expected), atol=1e-9)
    setup.close()


def test_servo_setup_defaults_in_image_mode():
    scn = load_scenario("paradigm1", sensor={"mode": "image"})
    setup = servo_setup(scn)
    assert isinstance(setup.sensor, ImageSensor) and not setup.sensor.rgb and setup.loop.track_peaks
    assert setup.controller.gain == 1.0
    setup.close()
    image = paradigm1_setup("image")
    assert not image.sensor.rgb and image.sensor.effects == SensorEffects()
    image.close()
