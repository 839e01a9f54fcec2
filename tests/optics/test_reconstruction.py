"""Reconstruction (eqs. 12-19): round trips, vertical disparity, OpenCV cross-check."""

import cv2
import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.optics import PSVSConfig, depth_error, project_exact, project_pinhole, reconstruct, vertical_disparity
from psvs_sim.optics.model_error import common_view_grid
from psvs_sim.optics.reconstruction import magnification_ratio, pair_geometry, reconstruct_case1, reconstruct_case2

CONFIGS = [(case, model) for case in (1, 2) for model in ("fit", "eq11")]


def working_volume(c, depths=(0.25, 0.4, 0.55, 0.8, 1.0, 1.3, 2.0)):
    return np.vstack([common_view_grid(c, z, 7) for z in depths])


@pytest.mark.parametrize("case, model", CONFIGS)
def test_pinhole_round_trip(case, model):
    """Project with the virtual pinholes, reconstruct with the paper's equations: 1e-9 m.
    This proves the restored signs of eqs. 12-19 for both cases."""
    c = PSVSConfig(case=case, centre_model=model)
    pts = working_volume(c)
    pr = project_pinhole(c, pts)
    assert pr.visible.all()
    assert np.abs(reconstruct(c, pr.uv[0], pr.uv[1]) - pts).max() < 1e-9


@pytest.mark.parametrize("model", ["fit", "eq11"])
def test_paper_form_equations_round_trip(model):
    """eqs. 12-14 and 17-19 with the paper's parameters (b, m, l read off the virtual
    centres: O2 = (b/2 + m, 0, -b/2 + l) in case 1, (b/2 + m + l, 0, -b/2) in case 2) give
    back the points the virtual pinholes projected."""
    for case, solve in ((1, reconstruct_case1), (2, reconstruct_case2)):
        c = PSVSConfig(case=case, centre_model=model)
        pts = working_volume(c)
        uv = project_pinhole(c, pts).uv
        b = c.baseline_m
        o2 = c.centres_m["right"]
        params = (o2[0] - b / 2, o2[2] + b / 2) if case == 1 else (o2[0] - b / 2,)
        assert case == 1 or abs(o2[2] + b / 2) < 1e-15  # case 2: O2 on the left centre's plane
        got = solve(uv[0], uv[1], c.f_px, c.principal_point, b, *params)
        assert np.abs(got - pts).max() < 1e-9


@pytest.mark.parametrize("case", [1, 2])
def test_exact_round_trip_is_exact_without_refraction(case):
    """The exact projection is a pinhole when the splitter is ideally thin: then exact
    projection -> reconstruction returns the points to 1e-9 m."""
    c = PSVSConfig(case=case, plate_thickness_m=0.0)
    pts = working_volume(c)
    ex = project_exact(c, pts)
    assert np.abs(reconstruct(c, ex.uv[0], ex.uv[1]) - pts).max() < 1e-9


def test_signs_of_the_views():
    """A point on the axis appears right of centre in the left view, left of it in the right view."""
    c = PSVSConfig()
    uv = project_exact(c, [0, 0, 0.55]).uv[:, 0]
    assert uv[0, 0] > c.K[0, 2] > uv[1, 0]
    # eq. 17 inverted; 1e-4 relative is the pinhole model error of the plate on the axis
    assert uv[0, 0] - uv[1, 0] == pytest.approx(c.f_px * c.effective_baseline_m / 0.6, rel=3e-4)


def test_case2_has_no_vertical_disparity():
    c = PSVSConfig(case=2)
    pts = working_volume(c)
    pr = project_pinhole(c, pts)
    assert np.abs(pr.uv[0, :, 1] - pr.uv[1, :, 1]).max() < 1e-9
    assert np.abs(vertical_disparity(c, pts)).max() == 0.0


@pytest.mark.parametrize("model", ["fit", "eq11"])
def test_case1_vertical_disparity_matches_eq16(model):
    c = PSVSConfig(case=1, centre_model=model)
    pts = working_volume(c)
    pr = project_pinhole(c, pts)
    measured = pr.uv[0, :, 1] - pr.uv[1, :, 1]
    assert np.abs(measured - vertical_disparity(c, pts)).max() < 1e-9
    # eq. 16 by hand for one point: y f l / ((z + b/2)(z + b/2 - l)), sign per our view naming
    y, z, l = 0.05, 0.5, c.centres_m["right"][2] + 0.05
    assert vertical_disparity(c, [0.0, y, z])[0] == pytest.approx(-y * c.f_px * l / ((z + 0.05) * (z + 0.05 - l)), rel=1e-12)
    assert abs(vertical_disparity(c, [0.0, y, z])[0]) > 0.1  # visible: a few tenths of a pixel at 0.5 m
    # the right view is magnified: a vertical segment is longer there by eq. 16's ratio
    seg = project_pinhole(c, [[0.0, -y, z], [0.0, y, z]]).uv
    ratio = (seg[1, 1, 1] - seg[1, 0, 1]) / (seg[0, 1, 1] - seg[0, 0, 1])
    assert ratio == pytest.approx(magnification_ratio(c, z)[()], rel=1e-12) and ratio > 1


@pytest.mark.parametrize("case, model", CONFIGS)
def test_agrees_with_opencv_triangulation(case, model):
    """cv2.triangulatePoints with the virtual cameras' projection matrices K [I | -O]."""
    c = PSVSConfig(case=case, centre_model=model)
    pts = working_volume(c)
    pr = project_pinhole(c, pts)
    P = {v: c.K @ np.hstack([np.eye(3), -c.centres_m[v][:, None]]) for v in ("left", "right")}
    X = cv2.triangulatePoints(P["left"], P["right"], pr.uv[0].T.copy(), pr.uv[1].T.copy())
    X = (X[:3] / X[3]).T
    ours = reconstruct(c, pr.uv[0], pr.uv[1])
    assert np.abs(ours - X).max() < 1e-8
    # and with pixel noise the two still agree on depth to a small fraction of the error
    rng = np.random.default_rng(0)
    noisy = pr.uv + rng.normal(0, 0.2, pr.uv.shape)
    X = cv2.triangulatePoints(P["left"], P["right"], noisy[0].T.copy(), noisy[1].T.copy())
    X = (X[:3] / X[3]).T
    ours = reconstruct(c, noisy[0], noisy[1])
    spread = np.abs(ours[:, 2] - pts[:, 2]).max()
    assert np.abs(ours[:, 2] - X[:, 2]).max() < 0.05 * spread


def test_non_positive_disparity():
    c = PSVSConfig()
    left = np.array([[300.0, 240.0], [330.0, 240.0], [310.0, 200.0]])
    right = np.array([[310.0, 240.0], [300.0, 240.0], [310.0, 200.0]])
    with pytest.raises(InvalidInputError, match=r"disparity .* rows \[0, 2\]"):
        reconstruct(c, left, right)
    out = reconstruct(c, left, right, invalid="nan")
    assert np.isnan(out[[0, 2]]).all() and np.isfinite(out[1]).all()
    with pytest.raises(InvalidInputError, match="invalid"):
        reconstruct(c, left, right, invalid="ignore")
    with pytest.raises(InvalidInputError, match="uv_right"):
        reconstruct(c, left, right[:2])
    with pytest.raises(InvalidInputError, match="uv_left"):
        reconstruct(c, [[1.0, np.nan]], [[0.0, 0.0]])


@pytest.mark.parametrize("case", [1, 2])
def test_depth_error_is_the_first_order_derivative(case):
    """dZ = Z'^2 dd / (f b'), Z' = Z + b/2, against a finite difference of the reconstruction."""
    c = PSVSConfig(case=case)
    for z in (0.4, 0.55, 1.0, 1.3):
        uv = project_pinhole(c, [0.0, 0.0, z]).uv[:, 0]
        dd = 1e-3
        dz = reconstruct(c, uv[0], uv[1] + [dd, 0.0])[0, 2] - z
        # case 1: l/Z' corrections of eq. 12 (l ~ 1.5 mm) make it first-order only
        assert depth_error(c, z, dd)[()] == pytest.approx(dz, rel=1e-5 if case == 2 else 1e-2)
    # paper-sized figure: 0.1 px of disparity at 550 mm
    assert depth_error(PSVSConfig(), 0.55, 0.1)[()] == pytest.approx(0.6**2 * 0.1 / (1627.6 * PSVSConfig().effective_baseline_m), rel=1e-12)


def _pair_geometries(config, L, R):
    """pair_geometry (the candidate-pair kernel's per-pair core) of each row: points (N, 3),
    Jacobians (N, 3, 4), epipolar residuals (N,)."""
    n = len(L)
    points, jacobian, epipolar_px = np.empty((n, 3)), np.empty((n, 3, 4)), np.empty(n)
    for k in range(n):
        epipolar_px[k] = pair_geometry(*L[k], *R[k], config.pair_terms, points[k], jacobian[k])
    return points, jacobian, epipolar_px


@pytest.mark.parametrize("case, model", CONFIGS)
def test_pair_jacobian_and_epipolar_residual(case, model):
    """pair_geometry against independent truths: its points are reconstruct's, its
    Jacobian the central difference of reconstruct (1e-3 px steps), its residual the
    distance to the pinhole reprojections (noisy pixels, rows moved apart)."""
    c = PSVSConfig(case=case, centre_model=model)
    pts = working_volume(c, depths=(0.25, 0.55, 1.3))
    uv = project_pinhole(c, pts).uv + np.random.default_rng(3).normal(0, 0.7, (2, len(pts), 2))
    L, R = uv[0], uv[1]
    points, jacobian, epipolar_px = _pair_geometries(c, L, R)
    assert np.array_equal(points, reconstruct(c, L, R))
    h = 1e-3
    for k in range(4):
        dL, dR = np.zeros((2, 2)), np.zeros((2, 2))
        (dL if k < 2 else dR)[0, k % 2] = h
        num = (reconstruct(c, L + dL[0], R + dR[0]) - reconstruct(c, L - dL[0], R - dR[0])) / (2 * h)
        assert np.abs(jacobian[:, :, k] - num).max() <= 1e-8 * np.abs(num).max() + 1e-15
    e = project_pinhole(c, points).uv - uv
    want = np.sqrt((e * e).sum(axis=-1)).max(axis=0)
    assert want.max() > 0.5  # the noise moved the pixels off their epipolar lines
    assert np.abs(epipolar_px - want).max() < 1e-9


def test_bad_shapes_and_many_bad_rows_are_named():
    c = PSVSConfig()
    left = np.array([[330.0, 240.0], [331.0, 241.0]])
    with pytest.raises(InvalidInputError, match="same shape"):
        reconstruct(c, left[:1], left - [10.0, 0.0])  # the left one shorter as well
    with pytest.raises(InvalidInputError, match=r"uv_left must have shape \(2,\) or \(N, 2\)"):
        reconstruct(c, np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(InvalidInputError, match=r"uv_left must have shape \(2,\) or \(N, 2\), got \(\)"):
        reconstruct(c, 330.0, 300.0)  # a number is not a pixel
    # the mode is matched by value: one built at run time raises as the literal does
    with pytest.raises(InvalidInputError, match="disparity"):
        reconstruct(c, left - [40.0, 0.0], left, invalid="".join(["ra", "ise"]))
    with pytest.raises(InvalidInputError, match="in front of the virtual cameras"):
        depth_error(c, c.centres_m["left"][2], 1.0)  # on the virtual centres' plane: Z' = 0
    # Seven bad rows: the message shows the first five and says there are more.
    bad = np.tile([[300.0, 240.0]], (7, 1))
    with pytest.raises(InvalidInputError, match=r"at rows \[0, 1, 2, 3, 4\] \.\.\.$"):
        reconstruct(c, bad, bad)


@pytest.mark.parametrize("case", [1, 2])
def test_unchecked_pairs_take_the_disparity_from_the_columns(case):
    from psvs_sim.optics.reconstruction import reconstruct_pairs

    c = PSVSConfig(case=case)
    pr = project_pinhole(c, working_volume(c, (0.4, 1.0)))
    L, R = pr.uv[0].astype(float), pr.uv[1].astype(float)
    np.testing.assert_array_equal(reconstruct_pairs(c, L, R), reconstruct(c, L, R))


def test_vertical_disparity_needs_points_in_front_of_both_cameras():
    c = PSVSConfig(case=1)
    z1, z2 = c.centres_m["left"][2], c.centres_m["right"][2]
    assert z2 > z1  # case 1: the right centre lies l = 1.5 mm ahead of the left one
    for z in (z2, 0.5 * (z1 + z2)):  # on the right camera's plane; between the two planes
        with pytest.raises(InvalidInputError, match="in front of both"):
            vertical_disparity(c, [[0.0, 0.01, 0.5], [0.0, 0.01, z]])
