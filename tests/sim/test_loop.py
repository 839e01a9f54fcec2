import math

import mujoco
import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.perception.result import PerceptionResult
from psvs_sim.sim.loop import ServoLoop, Timing
from psvs_sim.sim.sensing import true_T_cam_tob
from psvs_sim.sim.servo import paradigm1_setup
from psvs_sim.sim.world import TOB_BODY


@pytest.fixture(scope="module")
def setup():
    return paradigm1_setup("fast", noise=False)


class ScriptedSensor:
    """Records when it is asked for a frame; reports 'lost' inside [lost_from, lost_to)."""

    mode = "scripted"

    def __init__(self, inner, clock, lost_from=math.inf, lost_to=math.inf):
        self.inner, self.clock, self.lost_from, self.lost_to = inner, clock, lost_from, lost_to
        self.calls = []

    def measure(self, world):
        t = self.clock()
        self.calls.append(t)
        if self.lost_from <= t < self.lost_to:
            return PerceptionResult("lost", reason="scripted")
        return self.inner.measure(world)


def make_loop(setup, timing=None, loop_kw=None, **kw):
    holder = {}
    sensor = ScriptedSensor(setup.sensor, lambda: holder["loop"].time, **kw)
    loop = ServoLoop(setup.world, setup.loop.limits, sensor, np.random.default_rng(0), timing, **(loop_kw or {}))
    holder["loop"] = loop
    loop.reset(setup.q0, setup.T_world_tob, 0)
    return loop, sensor


@pytest.mark.parametrize("latency", [0.0, 1 / 60, 0.030, 0.050])
def test_controller_sees_the_newest_available_frame(setup, latency):
    timing = Timing(latency_s=latency)
    loop, sensor = make_loop(setup, timing)
    for c in range(1, 60):
        loop.run_cycle()
        t = c * timing.control_dt
        # brute force: newest exposure k/60 whose result is available (k/60 + latency <= t);
        # the initial frame (k = 0) is available from the start
        k = max([0] + [k for k in range(1, 200) if k / 60 + latency <= t + 1e-9])
        assert loop.frame.index == k and loop.cycle == c
        assert loop.frame.exposure_s == pytest.approx(k / 60)
        assert loop.frame_age_s == pytest.approx(t - k / 60)
    # the scene of exposure k is taken at the first physics instant at or after k/60
    for t_taken in sensor.calls[1:]:
        k = math.floor(t_taken * 60 + 1e-6)
        assert -1e-9 <= t_taken - k / 60 < timing.physics_dt


def test_the_initial_frame_is_the_scene_at_rest_available_at_once(setup):
    loop, sensor = make_loop(setup)
    assert (loop.peak_velocity_ratio, loop.peak_acceleration_ratio, loop.cycle, loop.time) == (0.0, 0.0, 0, 0.0)
    assert (loop.frame.index, loop.frame.exposure_s, loop.frame.available_s) == (0, 0.0, 0.0)
    assert sensor.calls == [0.0] and loop.frames_processed == 1 and loop.frame_age_s == 0.0


def test_a_target_moved_before_an_exposure_is_seen_where_it_was_moved(setup):
    """A ``before_exposure`` hook moves the TOB (a mocap body); what a renderer reads, the
    body's world position, must be the moved one when the sensor measures."""
    world = setup.world
    body = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, TOB_BODY)
    seen = []

    class Mover:
        def before_exposure(self, loop):
            T = loop.world.T_world_tob.copy()
            T[0, 3] += 0.001
            loop.world.set_tob_pose(T)

    class Seer(ScriptedSensor):
        def measure(self, w):
            seen.append((w.data.xpos[body].copy(), w.T_world_tob[:3, 3].copy()))
            return super().measure(w)

    loop = ServoLoop(world, setup.loop.limits, Seer(setup.sensor, lambda: 0.0), np.random.default_rng(0),
                     hooks=[Mover()])
    loop.reset(setup.q0, setup.T_world_tob, 0)
    for _ in range(10):
        loop.run_cycle()
    assert len(seen) > 5
    for xpos, where in seen:
        np.testing.assert_allclose(xpos, where, rtol=0, atol=1e-12)
    assert seen[-1][1][0] - seen[0][1][0] == pytest.approx(0.001 * (len(seen) - 1))


def test_a_loop_without_a_camera_processes_no_frame(setup):
    loop = ServoLoop(setup.world, setup.loop.limits, None, np.random.default_rng(0))
    loop.reset(setup.q0, setup.T_world_tob, 0)
    for _ in range(5):
        loop.run_cycle()
    assert loop.frame is None and loop.frames_processed == 0 and loop.cycle == 5


def test_reset_resets_a_sensor_that_keeps_state(setup):
    resets = []
    loop, sensor = make_loop(setup)
    sensor.reset = lambda: resets.append(loop.time)
    loop.run_cycle()
    loop.reset(setup.q0, setup.T_world_tob, 1)
    assert resets == [pytest.approx(loop.timing.control_dt)]  # once, before the counters went back to 0


def test_the_loop_runs_the_physics_at_its_timing(setup):
    model = setup.world.model
    kept = model.opt.timestep
    try:
        model.opt.timestep = 0.008  # a multiple of the loop's, and so a step too long
        loop, _ = make_loop(setup, Timing(physics_dt=0.004))
        assert model.opt.timestep == 0.004
        loop.run_cycle()
        assert loop.step_count == 7 and setup.world.data.time == pytest.approx(0.028)
    finally:
        model.opt.timestep = kept


class Exposures:
    """A hook recording every frame the loop processes."""

    def __init__(self):
        self.frames = []

    def after_exposure(self, loop, frame):
        self.frames.append(frame)


@pytest.mark.parametrize("dropout,jitter", [(0.0, 0.04), (0.3, 0.0), (0.3, 0.04)])
def test_with_dropout_and_jitter_the_controller_sees_the_newest_frame_that_arrived(setup, dropout, jitter):
    """Brute force from the documented draws: frame j = 1, 2, ... in order draws its loss
    (U < p, when p > 0) and then its extra delay (jitter x U, when jitter > 0) from
    default_rng([seed, 1]); at every cycle the controller has the newest exposure that has
    arrived, whatever the order of arrival (a jitter over 1/60 s reorders frames)."""
    latency, seed = 0.03, 0
    timing = Timing(latency_s=latency, latency_jitter_s=jitter)
    record = Exposures()
    loop, sensor = make_loop(setup, timing, loop_kw={"frame_dropout_probability": dropout, "hooks": [record]})
    draws = np.random.default_rng([seed, 1])
    arrival = {0: 0.0}
    for j in range(1, 300):
        lost = dropout > 0 and draws.random() < dropout
        extra = jitter * draws.random() if jitter else 0.0
        arrival[j] = math.inf if lost else j / 60 + latency + extra
    seen = set()
    for c in range(1, 150):
        loop.run_cycle()
        t = c * timing.control_dt
        newest = max(j for j, a in arrival.items() if a <= t + 1e-9)
        assert loop.frame.index == newest, c
        assert loop.frame.available_s == pytest.approx(arrival[newest], abs=1e-12)
        seen.add(newest)
    exposed = range(1, loop._next_exposure)
    assert loop.frames_dropped == sum(arrival[j] == math.inf for j in exposed)
    # every processed frame was read, but those still in transit at the end; no lost one was processed
    processed = [f.index for f in record.frames]
    assert len(sensor.calls) == loop.frames_processed == len(processed)  # the initial frame included
    assert all(arrival[k] < math.inf for k in processed)
    assert all(k in seen or arrival[k] > loop.time for k in processed)
    if jitter > 1 / 60:
        assert any(arrival[j + 1] < arrival[j] < math.inf for j in exposed)  # frames did arrive out of order


@pytest.mark.parametrize("p", [-0.1, 1.5, float("nan")])
def test_a_dropout_probability_outside_0_1_is_refused(setup, p):
    with pytest.raises(InvalidInputError, match="frame_dropout_probability (must lie in|has a non-finite)"):
        make_loop(setup, loop_kw={"frame_dropout_probability": p})


def test_frames_nobody_reads_are_not_processed(setup):
    loop, sensor = make_loop(setup)
    for _ in range(100):
        loop.run_cycle()
    # one frame per control cycle is read at most (60 Hz camera, 35.7 Hz control)
    assert loop.frames_processed <= loop.cycle + 2
    assert loop.frames_processed == len(sensor.calls)


def test_timing_validation():
    with pytest.raises(InvalidInputError, match="multiple"):
        Timing(physics_dt=0.002, control_dt=0.029)
    with pytest.raises(InvalidInputError, match="camera_rate_hz"):
        Timing(camera_rate_hz=0.0)


def test_lost_target_brakes_within_limits_and_resumes(setup):
    loop, sensor = make_loop(setup, lost_from=0.6, lost_to=2.5)
    ctl = setup.controller
    lim = setup.loop.limits
    qd_prev = loop.world.qd.copy()
    lost_cycles, resumed, speeds = 0, False, []
    for _ in range(150):
        tracked = ctl.act(loop)
        loop.run_cycle()
        qd = loop.world.qd.copy()
        speeds.append(np.max(np.abs(qd)))
        lost_cycles += not tracked
        resumed = resumed or (lost_cycles > 0 and tracked)
        assert np.all(np.abs(qd) <= np.asarray(lim.velocity))
        assert np.all(np.abs(qd - qd_prev) / loop.timing.control_dt <= np.asarray(lim.acceleration))
        qd_prev = qd
    assert lost_cycles > 30 and resumed
    # moving fast before the loss; at rest before the target came back
    i_loss, i_back = int(0.6 / 0.028) + 1, int(2.5 / 0.028)
    assert speeds[i_loss] > 0.02
    assert speeds[i_back - 1] < 1e-3


def test_world_flange_matches_pinocchio(setup):
    loop = setup.loop
    loop.reset(setup.q0, setup.T_world_tob, 0)
    np.testing.assert_allclose(loop.world.T_world_flange(), setup.kin.forward(setup.q0), atol=1e-9)


def test_camera_pose_matches_the_rendered_camera(setup):
    """The world's camera pose (flange @ hand-eye) vs the MuJoCo camera placed by the sensor."""
    from psvs_sim.sensor.complex_camera import ComplexCamera

    loop = setup.loop
    loop.reset(setup.q0, setup.T_world_tob, 0)
    cam = ComplexCamera(loop.world.model, loop.world.config)
    np.testing.assert_allclose(cam.camera_pose_world(loop.world.data), loop.world.T_world_cam(), atol=1e-9)
    np.testing.assert_allclose(cam.tob_pose_cam(loop.world.data), true_T_cam_tob(loop.world), atol=1e-9)


def test_peak_ratios_are_the_per_physics_step_maxima(setup):
    """The loop's peak |qd| / limit and |qdd| / limit (finite differences over one physics
    step) against a brute-force record of the joint velocity after every physics step."""
    loop, _ = make_loop(setup)
    world, dt = loop.world, loop.timing.physics_dt
    record = []  # qd before every physics step, then after the last one
    inner = loop.limiter

    class Recording:  # the loop steps its limiter once before every physics step
        def __getattr__(self, name):
            return getattr(inner, name)

        def step(self):
            record.append(world.qd.copy())
            return inner.step()

    ctl = setup.controller
    for _ in range(20):  # moving at the end of this first episode...
        ctl.act(loop)
        loop.run_cycle()
    assert np.abs(world.qd).max() > 0.01
    loop.reset(setup.q0, setup.T_world_tob, 0)  # ... and at rest at the start of the next
    loop.limiter = Recording()
    for _ in range(60):
        ctl.act(loop)
        loop.run_cycle()
    record.append(world.qd.copy())
    qd = np.array(record)
    assert len(qd) == loop.step_count + 1
    lim = setup.loop.limits
    v_ratio = np.max(np.abs(qd[1:]) / np.asarray(lim.velocity))
    a_ratio = np.max(np.abs(np.diff(qd, axis=0)) / (dt * np.asarray(lim.acceleration)))
    assert v_ratio > 0.01 and a_ratio > 0.01  # the arm did move
    assert loop.peak_velocity_ratio == v_ratio
    assert loop.peak_acceleration_ratio == a_ratio
