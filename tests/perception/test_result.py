"""PerceptionResult: the status rules, the derived views (LEDs seen, disparities, 1-sigma) and
its JSON summary, against values written out by hand and SciPy's Euler angles."""

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim.perception.detection import Blob
from psvs_sim.perception.result import STATUSES, PerceptionResult

NAN = math.nan


def _pose(xyz_m, rpy_deg):
    T = np.eye(4)
    # the paper's state vector (thx, thy, thz) is R = Rz(thz) Ry(thy) Rx(thx): SciPy's extrinsic "xyz"
    T[:3, :3] = Rotation.from_euler("xyz", rpy_deg, degrees=True).as_matrix()
    T[:3, 3] = xyz_m
    return T


def test_every_status_but_found_is_made_without_a_pose_and_found_only_with_one():
    assert STATUSES == ("found", "partial", "lost", "ambiguous")
    for status in ("partial", "lost", "ambiguous"):
        r = PerceptionResult(status)
        assert not r.found and r.T_cam_tob is None
        with pytest.raises(ValueError, match="only a 'found' result carries a pose"):
            PerceptionResult(status, T_cam_tob=np.eye(4))
    assert PerceptionResult("found", T_cam_tob=np.eye(4)).found
    with pytest.raises(ValueError, match="a 'found' result needs T_cam_tob"):
        PerceptionResult("found")
    with pytest.raises(ValueError, match="status must be one of"):
        PerceptionResult("Found", T_cam_tob=np.eye(4))


def test_a_status_read_from_a_file_is_compared_by_value():
    found, lost = "".join(["fo", "und"]), "".join(["lo", "st"])  # equal to the literals, other objects
    assert PerceptionResult(found, T_cam_tob=np.eye(4)).found
    with pytest.raises(ValueError, match="a 'found' result needs T_cam_tob"):
        PerceptionResult(found)
    with pytest.raises(ValueError, match="only a 'found' result carries a pose"):
        PerceptionResult(lost, T_cam_tob=np.eye(4))


def test_an_led_is_seen_only_with_both_of_its_pixels_finite():
    r = PerceptionResult("partial",
                         uv_left=np.array([[100.0, 200.0], [NAN, 210.0], [300.0, 220.0]]),
                         uv_right=np.array([[40.0, 200.5], [150.0, 211.0], [320.0, NAN]]))
    assert r.leds_seen == [True, False, False]
    assert all(type(s) is bool for s in r.leds_seen)
    np.testing.assert_array_equal(r.disparity_px, [60.0, NAN, -20.0])
    assert PerceptionResult("lost").leds_seen == [False, False, False]


def test_pose_sigma_is_the_root_of_the_covariance_diagonal_with_negative_rounding_at_zero():
    assert PerceptionResult("lost").pose_sigma is None
    cov = np.diag([4e-6, 9e-6, 2.5e-5, 1e-4, 4e-4, -1e-20])
    cov[0, 1] = cov[1, 0] = 5e-6  # off-diagonal terms do not enter the 1-sigma
    r = PerceptionResult("found", T_cam_tob=np.eye(4), covariance=cov)
    np.testing.assert_array_equal(r.pose_sigma, [2e-3, 3e-3, 5e-3, 1e-2, 2e-2, 0.0])


def test_the_json_summary_in_si_with_the_papers_state_vector_and_nulls_for_unknowns():
    T = _pose([0.01, -0.02, 0.30], [5.0, -10.0, 20.0])
    blob = Blob(centroid=np.array([101.25, 47.5]), area_px=12, flux=NAN, peak=0.8, saturated_fraction=0.25,
                sigma_px=0.05, background=0.01, elongation=1.2, bbox=(99, 45, 5, 5))
    cov = np.diag([1e-6, 4e-6, 9e-6, np.radians(0.1) ** 2, np.radians(0.2) ** 2, np.radians(0.5) ** 2])
    timing = {"detect": 0.2}
    r = PerceptionResult(
        "found", reason="ok", blobs=[blob], blob_view=["left"], blob_led=[2],
        uv_left=np.array([[10.0, 20.0], [30.0, 40.0], [50.0, 60.0]]),
        uv_right=np.array([[7.0, 20.0], [NAN, 40.0], [44.0, 60.0]]),
        points_cam=np.array([[0.0, 0.0, 0.3], [NAN, NAN, NAN], [0.01, 0.0, 0.3]]),
        unlabelled_pairs=[(np.array([1.0, 2.0]), np.array([0.5, 2.0]), np.array([0.0, NAN, 0.2]))],
        T_cam_tob=T, covariance=cov, side_lengths_m=np.array([0.04, 0.05, NAN]), fit_chi2=1.5,
        disparity_mode_px=6.5, n_hypotheses=3, model="general", timing_ms=timing)
    d = r.to_json_dict()
    json.dumps(d, allow_nan=False)  # every unknown became null
    assert d["status"] == "found" and d["reason"] == "ok" and d["model"] == "general"
    assert d["leds_seen"] == [True, False, True]
    assert d["blobs"] == [{"u_px": 101.25, "v_px": 47.5, "area_px": 12, "flux": None, "peak": 0.8,
                           "background": 0.01, "saturated_fraction": 0.25, "sigma_px": 0.05, "elongation": 1.2,
                           "view": "left", "led": 2}]
    assert d["uv_left_px"] == [[10.0, 20.0], [30.0, 40.0], [50.0, 60.0]]
    assert d["uv_right_px"] == [[7.0, 20.0], [None, 40.0], [44.0, 60.0]]
    assert d["disparity_px"] == [3.0, None, 6.0]
    assert d["points_cam_m"] == [[0.0, 0.0, 0.3], [None, None, None], [0.01, 0.0, 0.3]]
    assert d["unlabelled_pairs"] == [{"uv_left_px": [1.0, 2.0], "uv_right_px": [0.5, 2.0],
                                      "point_cam_m": [0.0, None, 0.2]}]
    assert d["T_cam_tob"] == T.tolist()
    np.testing.assert_allclose(d["pose_mm_deg"], [10.0, -20.0, 300.0, 5.0, -10.0, 20.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["pose_sigma_mm_deg"], [1.0, 2.0, 3.0, 0.1, 0.2, 0.5], rtol=1e-14)
    assert d["side_lengths_mm"] == [40.0, 50.0, None]
    assert (d["fit_chi2"], d["disparity_mode_px"], d["n_hypotheses"]) == (1.5, 6.5, 3)
    assert d["timing_ms"] == timing
    d["timing_ms"]["detect"] = 9.0  # the summary is a copy: the result keeps its own timings
    assert r.timing_ms == {"detect": 0.2}


def test_the_json_summary_of_a_result_without_a_pose():
    d = PerceptionResult("lost", reason="no blobs").to_json_dict()
    json.dumps(d, allow_nan=False)
    assert d["T_cam_tob"] is None and d["pose_mm_deg"] is None and d["pose_sigma_mm_deg"] is None
    assert d["side_lengths_mm"] is None and d["fit_chi2"] is None and d["n_hypotheses"] == 0
    assert d["uv_left_px"] == d["uv_right_px"] == [[None, None]] * 3 and d["points_cam_m"] == [[None] * 3] * 3
    assert d["blobs"] == [] and d["unlabelled_pairs"] == [] and d["model"] == "paper_eqs_12_19"
