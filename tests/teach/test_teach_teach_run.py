"""The teach run on the circle: recording on the 70 ms grid, accuracy against the true TOB and the circle itself."""

import numpy as np
import pytest

from psvs_sim.teach.shapes import CIRCLE_RADIUS_M
from psvs_sim.teach.teach import run_teach, teach_setup


@pytest.fixture(scope="module")
def circle_run():
    setup = teach_setup("circle", seed=3, noise=True)
    run = run_teach(setup, progress=False)
    yield setup, run
    setup.servo.close()


def test_recorded_every_70_ms_and_within_3x_the_measured_error(circle_run):
    setup, run = circle_run
    taught, s = run.taught, run.summary
    assert taught.record_cycle_s == 0.07
    k = taught.t_s / 0.07
    assert np.allclose(k, np.round(k), atol=1e-9) and np.all(np.diff(np.round(k)) >= 1)
    assert s["lost_cycles"] == 0 and len(taught) == int(np.ceil(setup.operator.duration / 0.07 - 1e-9))
    # Recorded against the true TOB: 0.0149 mm rms / 0.051 mm max measured (seed 3); about 3x.
    assert s["teach_rms_error_mm"] < 0.045 and s["teach_max_error_mm"] < 0.15
    assert s["max_joint_velocity_ratio"] <= 1.0 and s["max_joint_acceleration_ratio"] <= 1.0


def test_recorded_pin_tip_lies_on_the_circle(circle_run):
    setup, run = circle_run
    pin = run.taught.poses() @ setup.operator.T_tob_pin
    centre = setup.operator.path.point(0.0) - [0.0, CIRCLE_RADIUS_M, 0.0]  # make_shape's circle
    d = pin[:, :3, 3] - centre
    radial = np.hypot(d[:, 0], d[:, 1]) - CIRCLE_RADIUS_M
    assert np.max(np.abs(radial)) < 1e-3 and np.max(np.abs(d[:, 2])) < 1e-3  # tremor 0.1 mm + sensor


def test_feedforward_keeps_the_target_closer(circle_run):
    _, run = circle_run
    plain = teach_setup("circle", seed=3, noise=True, feedforward=False)
    try:
        other = run_teach(plain, progress=False)
    finally:
        plain.servo.close()
    assert run.summary["servo_tracking_rms_mm"] < 0.8 * other.summary["servo_tracking_rms_mm"]
