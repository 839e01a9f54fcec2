"""perception.correspondence's entry points against scenes whose answer is known by
construction: pair_features on planar grids projected exactly (every true pair shares one
disparity), match in a calibrated general model against the true LED positions and a
finite-difference covariance in its camera frame, the candidate cap, the merged-blob test
and the settings' refusals."""

import numpy as np
import pytest
from led_scenes import led_pixels

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, rpy_to_matrix, transform_points
from psvs_sim.optics import PSVSConfig, project_pinhole, reconstruct
from psvs_sim.perception import correspondence as corr
from psvs_sim.perception.correspondence import MatchSettings, candidate_pairs, match, pair_features
from psvs_sim.perception.two_view import CalibratedPSVS
from psvs_sim.targets import LedTarget

CASE2 = PSVSConfig(case=2)  # pinhole views without a plate: a fronto-parallel plane has one disparity
#: The realistic PSVS without a plate (tilted mirrors, lens distortion, sensor tilt): its
#: calibrated model is exact without a calibration (as in test_two_view).
THIN = PSVSConfig.realistic(plate_thickness_m=0.0, splitter_thickness_error_m=0.0)


def _grid(xs, ys, z):
    """Pixels of a fronto-parallel grid at depth z in CASE2: all left views, then all right
    views (true pairs (k, n + k)), and the common disparity."""
    X = np.array([[x, y, z] for y in ys for x in xs])
    uv = project_pinhole(CASE2, X).uv
    d = uv[0, :, 0] - uv[1, :, 0]
    assert np.ptp(d) < 1e-9  # one disparity (to rounding)
    return np.vstack([uv[0], uv[1]]), float(d[0])


def _depth_of_disparity(d_px):
    """The depth of an on-axis point whose CASE2 disparity is d_px (bisection: the disparity
    falls with depth)."""
    lo, hi = 0.15, 3.0
    for _ in range(60):
        z = 0.5 * (lo + hi)
        uv = project_pinhole(CASE2, np.array([[0.0, 0.0, z]])).uv[:, 0]
        lo, hi = (z, hi) if uv[0, 0] - uv[1, 0] > d_px else (lo, z)
    return 0.5 * (lo + hi)


def test_pair_features_of_a_periodic_grid_pick_the_disparity_not_the_spacing():
    """A 3 x 3 grid whose column spacing (about 102 px) is itself a plausible disparity and
    more popular (12 within-view pairs) than the true one (9 pairs, about 196 px): the
    spacing pairs only one of each row's three points per view (6 pairs), the disparity all
    nine, so it wins when several modes are tried, and the spacing when only one is."""
    c, d_true = _grid((-0.05, 0.0, 0.05), (-0.02, 0.0, 0.02), 0.8)
    n = len(c) // 2
    pairs, mode = pair_features(CASE2, c, 0.1)
    assert sorted(pairs) == [(k, n + k) for k in range(n)]
    assert mode == pytest.approx(d_true, abs=1e-9)
    # the spacing really is the most populated distance: tried alone, it pairs within views
    pairs1, mode1 = pair_features(CASE2, c, 0.1, n_modes=1)
    spacing = c[1, 0] - c[0, 0]
    assert len(pairs1) == 6 and mode1 == pytest.approx(spacing, abs=1e-9)
    assert all((i < n) == (j < n) for i, j in pairs1)  # both blobs in one view


def test_pair_features_window_is_two_counter_bins_unless_given():
    """A 4 x 2 grid plus one point nearer the camera whose disparity is 5 px above the grid's:
    outside the default window (2 bins of 2 px) of the grid's mode, inside a 6 px one; tried
    as its own mode it pairs only itself (the grid's points are 5 px away)."""
    c, d_true = _grid((-0.03, -0.01, 0.01, 0.03), (-0.02, 0.02), 0.8)
    n = len(c) // 2
    z = _depth_of_disparity(d_true + 5.0)
    e = project_pinhole(CASE2, np.array([[0.0, 0.005, z]])).uv[:, 0]
    assert abs((e[0, 0] - e[1, 0]) - (d_true + 5.0)) < 0.05
    c = np.vstack([c[:n], e[:1], c[n:], e[1:]])  # extra: left 8, right 17
    pairs, mode = pair_features(CASE2, c, 0.1)
    assert sorted(pairs) == [(k, n + 1 + k) for k in range(n)]
    assert mode == pytest.approx(d_true, abs=1e-9)
    pairs6, mode6 = pair_features(CASE2, c, 0.1, window_px=6.0)
    assert sorted(pairs6) == [(k, n + 1 + k) for k in range(n + 1)]
    assert mode6 == pytest.approx(d_true, abs=1e-9)  # the median of nine pairs: eight at the grid's


def test_pair_features_of_one_feature_is_its_pair():
    c, d_true = _grid((0.01,), (0.0,), 0.8)
    pairs, mode = pair_features(CASE2, c, 0.1)
    assert pairs == [(0, 1)] and mode == pytest.approx(d_true, abs=1e-9)


def test_pair_features_of_nothing_pairable():
    assert pair_features(CASE2, np.array([[100.0, 50.0], [300.0, 400.0]]), 0.1) == ([], None)
    assert pair_features(CASE2, np.zeros((0, 2)), 0.1) == ([], None)


@pytest.mark.parametrize("window_px", [-1.0, -1e-300, np.nan, "wide"])
def test_pair_features_refuses_a_window_that_pairs_nothing(window_px):
    """A negative or NaN window would take no candidate near any mode: no pairs and a NaN
    mode (NumPy's median of nothing) instead of an error."""
    c, _ = _grid((-0.03, 0.03), (0.0,), 0.8)
    with pytest.raises(InvalidInputError, match="window_px (must be >= 0|has a non-finite|must be numeric)"):
        pair_features(CASE2, c, 0.1, window_px=window_px)
    with pytest.raises(InvalidInputError, match="window_px (must be >= 0|has a non-finite|must be numeric)"):
        pair_features(CASE2, np.zeros((0, 2)), 0.1, window_px=window_px)
    assert len(pair_features(CASE2, c, 0.1, window_px=1e-9)[0]) == 2  # the grid's disparities agree to 1e-9
    assert len(pair_features(CASE2, c, 0.1, window_px=0.0)[0]) >= 1  # zero is a window: the mode's own pair


@pytest.fixture(scope="module")
def thin_model():
    return CalibratedPSVS.from_config(THIN)


def _fd_camera_covariance(model, left_px, right_px, sig_l, sig_r, h=1e-4):
    """J diag(sig_l^2, sig_l^2, sig_r^2, sig_r^2) J^T, J the central-difference Jacobian of the
    camera-frame point (the model's to_camera of the equivalent PSVS's reconstruction) with
    respect to the rectified pixels."""
    J = np.empty((3, 4))
    for k in range(4):
        e = np.zeros(4)
        e[k] = h
        plus = reconstruct(model.equivalent, left_px + e[:2], right_px + e[2:])
        minus = reconstruct(model.equivalent, left_px - e[:2], right_px - e[2:])
        J[:, k] = (model.to_camera(plus) - model.to_camera(minus))[0] / (2 * h)
    return J @ np.diag([sig_l**2, sig_l**2, sig_r**2, sig_r**2]) @ J.T


def test_match_in_a_calibrated_model_reports_in_its_camera_frame(thin_model):
    """The equivalent PSVS's frame is 5.9e-4 rad and 0.15 mm off the camera's: noise-free
    pixels must give the true LED positions and pose (measured 1.5e-12 m and 4.1e-12: the
    rectification's 1e-12 criterion), their covariances rotated into the camera frame
    (measured 3.7e-10 relative to the finite-difference covariance; left in the equivalent's
    frame they differ by 2.3e-4), and the pose and its covariance the camera frame's own
    weighted fit of those points (measured 1.4e-15 and 5.1e-15 relative; left unrotated
    2.6e-4). Tolerances: 3x the measured."""
    model, target = thin_model, LedTarget()
    assert np.abs(model.T_cam_equivalent[:3, 3]).max() > 1e-4  # the frames differ measurably
    T = make_pose(rpy_to_matrix(0.2, -0.1, 0.7), [0.01, -0.02, 0.6])
    X = transform_points(T, target.led_positions())
    c = model.project(X).reshape(-1, 2)
    sig = np.array([0.05, 0.1, 0.15, 0.2, 0.25, 0.3])
    m = match(model, c, sig, target)
    assert m.status == "found" and m.left == [0, 1, 2] and m.right == [3, 4, 5]
    assert np.abs(m.points - X).max() < 5e-12
    assert np.abs(m.T_cam_tob - T).max() < 1.2e-11
    left, right = model.rectify(c)
    for k in range(3):
        want = _fd_camera_covariance(model, left[k], right[3 + k], sig[k], sig[3 + k])
        assert np.abs(m.point_cov[k] - want).max() <= 1.2e-9 * np.abs(want).max()
    s = MatchSettings()
    ident = corr.pose.identify_leds(m.points, m.point_cov, target, s.model_sigma_m, s.fit_gate_chi2, s.apex_margin_chi2)
    assert ident.order == (0, 1, 2)
    assert np.abs(ident.T_cam_tob - m.T_cam_tob).max() < 4.5e-15
    assert np.abs(ident.covariance - m.covariance).max() <= 1.5e-14 * np.abs(ident.covariance).max()
    # candidate_pairs reports in the same frame (the same kernel and rotation: the same numbers)
    cand = candidate_pairs(model, c, sig)
    assert cand.left.tolist() == [0, 1, 2] and cand.right.tolist() == [3, 4, 5]
    assert np.array_equal(cand.points, m.points) and np.array_equal(cand.covariances, m.point_cov)


def test_partial_match_in_a_calibrated_model_reports_camera_frame_points(thin_model):
    """Two LEDs seen in both views: two unlabelled pairs, at the true camera-frame positions."""
    model, target = thin_model, LedTarget()
    T = make_pose(rpy_to_matrix(0.2, -0.1, 0.7), [0.01, -0.02, 0.6])
    X = transform_points(T, target.led_positions())
    uv = model.project(X)
    m = match(model, np.vstack([uv[0, :2], uv[1, :2]]), 0.1, target)
    assert m.status == "partial" and m.T_cam_tob is None and m.point_cov is None
    assert sorted((a, b) for a, b, _ in m.unlabelled) == [(0, 2), (1, 3)]
    for a, _, p in m.unlabelled:
        assert np.abs(p - X[a]).max() < 5e-12  # as the found match's points


CFG = PSVSConfig()  # the paper's PSVS (case 1, with the plate)


def _leds(y=-0.01):
    """Exact pixels (6, 2) of the TOB at 0.6 m, left views then right views (LED k: k, 3 + k)."""
    T = make_pose(rpy_to_matrix(0.2, 0.0, 0.4), [0.01, y, 0.60])
    return led_pixels(CFG, T)[0].reshape(-1, 2)


def test_too_few_blobs_are_lost_with_nothing_labelled():
    for c in (np.zeros((0, 2)), np.array([[300.0, 200.0]])):
        m = match(CFG, c, 0.1)
        assert m.status == "lost" and m.reason == f"{len(c)} blob(s): nothing to pair"
        assert m.left == [None, None, None] and m.right == [None, None, None]
        assert m.points.shape == (3, 3) and np.isnan(m.points).all()
        assert m.T_cam_tob is None and m.unlabelled == [] and m.n_hypotheses == 0


def test_two_targets_are_several_pairings_not_a_pose():
    """Two TOBs 7 cm apart: each is a consistent pairing, so neither may be reported."""
    m = match(CFG, np.vstack([_leds(), _leds(0.06)]), 0.1)
    assert m.status == "ambiguous" and m.T_cam_tob is None and m.unlabelled == []
    assert m.n_hypotheses == 2 and m.reason == "2 different pairings of the blobs all match the target"


def test_the_candidate_cap_keeps_the_best_residuals():
    """The target's three candidate pairs (epipolar residuals 0.003, 0.009, 0.04 px): capped
    at two, the two best remain and two pairs are a partial view; at three, all and the pose."""
    c = _leds()
    cand = candidate_pairs(CFG, c, 0.1)
    assert cand.left.tolist() == [0, 1, 2] and cand.right.tolist() == [3, 4, 5]
    best2 = sorted(np.argsort(cand.epipolar_px)[:2].tolist())
    assert best2 == [0, 1]
    m = match(CFG, c, 0.1, settings=MatchSettings(max_pairs=2))
    assert m.status == "partial" and sorted((a, b) for a, b, _ in m.unlabelled) == [(0, 3), (1, 4)]
    assert m.n_hypotheses == 0 and m.T_cam_tob is None  # two pairs make no triple
    m = match(CFG, c[[0, 2, 1, 3, 5, 4]], 0.1, settings=MatchSettings(max_pairs=2))  # LEDs 1 and 2 swapped
    assert m.status == "partial" and sorted((a, b) for a, b, _ in m.unlabelled) == [(0, 3), (2, 5)]
    m = match(CFG, c, 0.1, settings=MatchSettings(max_pairs=3))
    assert m.status == "found" and m.left == [0, 1, 2] and m.right == [3, 4, 5]


def test_merged_blobs_are_those_brighter_or_larger_than_the_ratio_times_the_lower_median():
    assert corr._merged_blobs(None, None, 1.6) == []
    assert corr._merged_blobs([1.0, 1.0, 1.0, 1.0, 1.0, 2.0], None, 1.6) == [5]
    assert corr._merged_blobs([1.0, 1.0, 1.0, 1.0, 1.0, 1.6], None, 1.6) == []  # strictly above
    assert corr._merged_blobs([1.0, 2.0], None, 1.6) == [1]  # lower median of two: the smaller
    assert corr._merged_blobs([5.0], [5.0], 1.6) == []  # one blob has nothing to compare with
    assert corr._merged_blobs([1.0, 1.0, 3.0, 1.0], [1.0, 4.0, 1.0, 1.0], 1.6) == [1, 2]  # either test, sorted
    assert corr._merged_blobs(None, [2.0, 2.0, 2.0, 9.0], 4.0) == [3] and corr._merged_blobs(None, [2.0, 2.0, 2.0, 9.0], 5.0) == []


def test_merged_blobs_make_a_view_without_a_pose_ambiguous():
    c = _leds()
    two = c[[0, 1, 3, 4]]  # two LEDs in both views: partial ...
    assert match(CFG, two, 0.1).status == "partial"
    m = match(CFG, two, 0.1, flux=[1.0, 1.0, 2.0, 1.0])  # ... unless a blob may hide a third LED
    assert m.status == "ambiguous" and m.reason == "blob(s) [2] look like merged LEDs (views overlapping)"
    m = match(CFG, two, 0.1, area=[1.0, 1.0, 1.0, 2.0])
    assert m.status == "ambiguous" and "blob(s) [3] look like merged" in m.reason
    lone = np.array([[300.0, 100.0], [200.0, 300.0]])  # no pair at all
    assert match(CFG, lone, 0.1).status == "lost"
    m = match(CFG, lone, 0.1, flux=[1.0, 3.0])
    assert m.status == "ambiguous" and m.reason == "blob(s) [1] look like merged LEDs and nothing pairs"
    # a found target is found whatever the flux says (the pose is the evidence)
    assert match(CFG, c, 0.1, flux=[1.0, 1.0, 1.0, 1.0, 1.0, 2.0]).status == "found"


@pytest.mark.parametrize("kw", [dict(z_min_m=0.0), dict(z_min_m=-0.1), dict(z_min_m=3.0), dict(z_min_m=4.0),
                                dict(z_max_m=np.inf), dict(z_min_m=np.nan)]
                         + [{name: v} for name in ("epipolar_tol_px", "k_sigma", "model_sigma_m", "fit_gate_chi2",
                                                   "apex_margin_chi2", "disparity_bin_px", "merge_ratio")
                            for v in (0.0, -1.0, np.nan, np.inf)])
def test_bad_settings_are_refused(kw):
    with pytest.raises(InvalidInputError, match=next(iter(kw)) if "z_" not in next(iter(kw)) else "z_min_m < z_max_m"):
        MatchSettings(**kw)


def test_settings_at_their_limits_are_taken():
    s = MatchSettings(z_min_m=1e-6, z_max_m=1e6, epipolar_tol_px=1e-9, k_sigma=1e-9, model_sigma_m=1e-12,
                      fit_gate_chi2=1e-9, apex_margin_chi2=1e-9, disparity_bin_px=1e-9, merge_ratio=1e-9)
    assert s.z_min_m == 1e-6 and s.merge_ratio == 1e-9
    assert MatchSettings(z_min_m=0.5, z_max_m=0.5000001).z_max_m == 0.5000001
