"""The scenario's disturbances in the loop: frame dropout, latency and jitter, occlusions, a moving
target, and the controller's belief; each against what it must do by construction."""

import numpy as np
import pytest

from psvs_sim.geometry import invert_pose
from psvs_sim.optics.projection import project_pinhole
from psvs_sim.perception.pipeline import estimate_from_pixels
from psvs_sim.scenario import load_scenario
from psvs_sim.sim.servo import servo_setup


def _run(scenario, cycles=150, seed=0, record=None):
    s = servo_setup(scenario)
    s.reset(s.start_q(np.random.default_rng(seed)), seed)
    for _ in range(cycles):
        s.controller.act(s.loop)
        s.loop.run_cycle()
        if record is not None:
            record(s)
    return s


def test_dropout_loses_the_drawn_fraction_of_frames_and_leaves_the_noise_draws_alone():
    frames = []
    s = _run(load_scenario("dropout20"), record=lambda s: frames.append(s.loop.frame.index))
    n_exposures = s.loop._next_exposure - 1
    p = s.loop.frames_dropped / n_exposures
    # binomial: 20 % of ~250 exposures, 4 standard deviations
    assert abs(p - 0.2) < 4 * np.sqrt(0.2 * 0.8 / n_exposures)
    assert all(s.loop._extra_latency(f) != np.inf for f in set(frames) if f > 0)  # no lost frame was ever read
    assert len(set(frames)) < len(frames)  # some cycles had no new frame: the controller held the old one


def test_latency_and_jitter_bound_every_frames_arrival():
    ages = []
    scn = load_scenario("paradigm1_random", timing={"latency_s": 0.1, "latency_jitter_s": 0.03})
    s = _run(scn, cycles=100, record=lambda s: ages.append((s.loop.frame.available_s - s.loop.frame.exposure_s,
                                                            s.loop.frame_age_s)))
    delays = np.array([d for d, _ in ages[10:]])
    assert np.all(delays >= 0.1 - 1e-12) and np.all(delays <= 0.13 + 1e-12) and np.ptp(delays) > 0.01
    frame_ages = np.array([a for _, a in ages[10:]])
    assert np.all(frame_ages >= 0.1 - 1e-9)  # never a frame younger than its latency


def test_occlusion_hides_the_led_in_its_window_only():
    statuses = []
    s = _run(load_scenario("occluded_apex"), cycles=80,
             record=lambda s: statuses.append((s.loop.frame.exposure_s, s.sensor.last_pixels.copy(),
                                               s.loop.frame.result.status)))
    for t, uv, status in statuses:
        hidden = 1.0 <= t < 1.5
        assert np.isnan(uv[:, 0]).all() == hidden
        assert (status != "found") == hidden


def test_a_constant_velocity_target_is_where_its_motion_puts_it_at_every_exposure():
    scn = load_scenario("moving_target")
    poses = []
    s = servo_setup(scn)
    s.reset(s.start_q(np.random.default_rng(0)), 0)
    T0 = s.T_world_tob
    for _ in range(50):
        s.controller.act(s.loop)
        s.loop.run_cycle()
        poses.append((s.loop.time, s.world.T_world_tob))
    for t, T in poses:
        assert np.allclose(T[:3, 3], T0[:3, 3] + [0.005 * t, 0, 0], atol=1e-12)
        assert np.allclose(T[:3, :3], T0[:3, :3], atol=1e-12)


def test_a_baseline_believed_1_percent_long_biases_the_servoed_distance_as_predicted():
    """First-order prediction from a second method: perception alone (the believed PSVS on the true
    PSVS's exact LED pixels at the goal) sees the TOB at ``Z' = k Z``; PBVS drives the believed pose
    to the goal, so the closed loop must settle where the true distance is ``0.550 / k``."""
    scn = load_scenario("paradigm1", sensor={"noise": False}, belief={"baseline_error_mm": 1.0})
    T = scn.T_cam_tob_desired
    leds = scn.target.led_positions() @ T[:3, :3].T + T[:3, 3]
    seen = estimate_from_pixels(scn.belief_config(), project_pinhole(scn.true_config(), leds).uv, 0.05, scn.target)
    k = seen.T_cam_tob[2, 3] / 0.550
    s = _run(scn, cycles=500)
    T_cam_tob = invert_pose(s.world.T_world_cam()) @ s.world.T_world_tob
    # measured: 546.455 mm against 546.457 predicted (the noise-free loop's floor is about 0.03 mm)
    assert T_cam_tob[2, 3] == pytest.approx(0.550 / k, abs=0.03e-3)
    assert 0.550 - T_cam_tob[2, 3] > 3e-3  # the error is real: 3.5 mm too close
