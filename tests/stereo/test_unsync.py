"""Seed 002's point: an unsynchronised rig in motion measures wrong depths, a synchronised one does not."""

import pytest

from psvs_sim.stereo.rig import StereoRigConfig
from psvs_sim.stereo.unsync import predicted_depth_error_m, shutter_offset_experiment


def test_depth_error_on_the_moving_arm_grows_with_offset_and_speed_and_matches_the_prediction():
    rows = shutter_offset_experiment(StereoRigConfig.ideal(), depth_m=1.0, speeds_mps=(0.1, 0.5), offsets_s=(0.0, 0.005, 0.02))
    err = {(r["speed_mps"], r["shutter_offset_ms"]): r["depth_error_mm"] for r in rows}
    for v in (0.1, 0.5):
        assert abs(err[(v, 0.0)]) < 0.2  # synchronised: no error at any speed
        assert abs(err[(v, 0.0)]) < abs(err[(v, 5.0)]) < abs(err[(v, 20.0)])
    assert abs(err[(0.1, 20.0)]) < abs(err[(0.5, 20.0)])
    for r in rows:
        # The rendered error is the effective-baseline prediction -Z v dt / (b + v dt) (to 0.3 mm + 2 %).
        assert r["depth_error_mm"] == pytest.approx(r["predicted_error_mm"], abs=0.3 + 0.02 * abs(r["predicted_error_mm"]))
        # ... and the exact projection from the cameras' true poses agrees with the formula.
        assert r["exact_error_mm"] == pytest.approx(r["predicted_error_mm"], abs=0.05 + 0.002 * abs(r["predicted_error_mm"]))


def test_prediction_by_hand():
    # b = 0.1 m, 10 mm of travel: Z b / (b + dx) = 1 m * 0.1 / 0.11.
    assert predicted_depth_error_m(1.0, 0.1, 1.0, 0.01) == pytest.approx(0.1 / 0.11 - 1.0)
    assert predicted_depth_error_m(1.0, 0.1, 5.0, 0.0) == 0.0
