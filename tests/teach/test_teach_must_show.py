"""Issue 6 must-show, end to end (slow): every shape taught to < 1 mm RMS and replayed to
< 0.5 mm RMS / < 2 mm max against the recorded path, limits never exceeded, on the cycles."""

import numpy as np
import pytest

from psvs_sim.teach.replay import run_replay
from psvs_sim.teach.replay_plan import plan_replay, replay_setup
from psvs_sim.teach.teach import run_teach, teach_setup


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["trapezium", "circle", "curve"])
def test_teach_and_replay(shape):
    setup = teach_setup(shape, seed=11)
    try:
        teach = run_teach(setup, progress=False)
    finally:
        setup.servo.close()
    s = teach.summary
    assert s["lost_cycles"] == 0 and s["record_times_on_grid"] and s["record_cycle_s"] == 0.07
    assert s["teach_rms_error_mm"] < 1.0
    kin, world, T_ft, T_tt, q_seed = replay_setup(teach.taught)
    plan = plan_replay(teach.taught, kin, T_ft, T_tt, q_seed)
    assert np.allclose(plan.tau_s, np.arange(len(plan.tau_s)) * 0.028, rtol=0, atol=1e-12)
    r = run_replay(plan, world, kin).summary
    assert r["rms_error_mm"] < 0.5 and r["max_error_mm"] < 2.0
    assert r["peak_velocity_ratio"] <= 1.0 and r["peak_acceleration_ratio"] <= 1.0
    assert r["reference_peak_jerk_ratio"] <= 1.0 + 1e-6


@pytest.mark.slow
def test_teach_on_rendered_images():
    from psvs_sim.teach.shapes import UserShape

    setup = teach_setup(UserShape([[-0.06, 0.0, 0.0], [-0.06, -0.03, 0.0]]), seed=2, mode="image")
    try:
        s = run_teach(setup, progress=False).summary
    finally:
        setup.servo.close()
    assert s["lost_cycles"] == 0 and s["teach_rms_error_mm"] < 1.0 and s["teach_max_error_mm"] < 2.0
