"""Seed 002's point: an unsynchronised rig in motion measures wrong depths, a synchronised one does not."""

import pytest

from psvs_sim.experiments.stereo.rig import StereoRigConfig
from psvs_sim.experiments.stereo.unsync import predicted_depth_error_m, shutter_offset_experiment


def test_depth_error_on_the_moving_arm_grows_with_offset_and_speed_and_matches_the_prediction():
    rows = shutter_offset_experiment(StereoRigConfig.ideal(), depth_m=1.0, speeds_mps=(0.1, 0.5), offsets_s=(0.0, 0.005, 0.02))
    err = {(r["speed_mps"], r["shutter_offset_ms"]): r["depth_error_mm"] for r in rows}
    for v in (0.1, 0.5):
        assert abs(err[(v, 0.0)]) < 0.0075  # synchronised: no error at any speed (0.0024 mm measured)
        assert abs(err[(v, 0.0)]) < abs(err[(v, 5.0)]) < abs(err[(v, 20.0)])
    assert abs(err[(0.1, 20.0)]) < abs(err[(0.5, 20.0)])
    for r in rows:
        # The rendered error is the effective-baseline prediction -Z v dt / (b + v dt), to 0.4 mm:
        # 2.6x the largest difference measured (0.15 mm, the rendered centroids).
        assert r["depth_error_mm"] == pytest.approx(r["predicted_error_mm"], abs=0.4)
        # ... and the exact projection from the cameras' true poses agrees with the formula, to
        # 1.5e-3 relative: 3x the largest measured (4.5e-4 at 0.5 m/s, 20 ms).
        assert r["exact_error_mm"] == pytest.approx(r["predicted_error_mm"], rel=1.5e-3, abs=1e-3)


def test_prediction_by_hand():
    # b = 0.1 m, 10 mm of travel: Z b / (b + dx) = 1 m * 0.1 / 0.11.
    assert predicted_depth_error_m(1.0, 0.1, 1.0, 0.01) == pytest.approx(0.1 / 0.11 - 1.0)
    assert predicted_depth_error_m(1.0, 0.1, 5.0, 0.0) == 0.0
