"""TOB pose, LED identity, uncertainty (first-order check against seed 002's
dZ = Z^2 dd / (f b)), and the paper's reconstruction against cv2.triangulatePoints."""

import cv2
import numpy as np
import pytest

from psvs_sim.geometry import make_pose, rot_x, rot_z, rpy_to_matrix, transform_points
from psvs_sim.optics import PSVSConfig, depth_error, project_pinhole, reconstruct
from psvs_sim.optics.reconstruction import pair_geometry
from psvs_sim.perception import pose, stereo
from psvs_sim.perception.pipeline import estimate_from_pixels
from psvs_sim.targets import LedTarget

TARGET = LedTarget()


def test_fit_and_identity_recover_the_frame_from_shuffled_points():
    rng = np.random.default_rng(0)
    cov = np.repeat(np.eye(3)[None] * 1e-10, 3, axis=0)
    for _ in range(50):
        T = make_pose(rpy_to_matrix(*rng.uniform(-0.5, 0.5, 2), rng.uniform(-np.pi, np.pi)), [0.05, -0.03, rng.uniform(0.4, 1.2)])
        P = transform_points(T, TARGET.led_positions())
        perm = rng.permutation(3)
        ident = pose.identify_leds(P[perm], cov, TARGET, 1e-4)
        assert ident.ok
        assert [perm[k] for k in ident.order] == [0, 1, 2]
        assert np.allclose(ident.T_cam_tob, T, atol=1e-9)
        # the frame definition: origin at the centroid, x toward the apex, z away from the camera
        assert np.allclose(ident.T_cam_tob[:3, 3], P.mean(axis=0))
        x = P[0] - P.mean(axis=0)
        assert np.allclose(ident.T_cam_tob[:3, 0], x / np.linalg.norm(x))
        assert ident.T_cam_tob[:3, 2] @ P.mean(axis=0) > 0
        assert np.allclose(pose.fit_pose(P, TARGET), T, atol=1e-9)


def test_a_triangle_of_the_wrong_size_is_rejected():
    cov = np.repeat(np.eye(3)[None] * 1e-10, 3, axis=0)
    P = transform_points(make_pose(t=[0, 0, 0.6]), LedTarget(base_m=0.066, height_m=0.055).led_positions())
    ident = pose.identify_leds(P, cov, TARGET, 2.5e-4)
    assert not ident.ok and "does not match" in ident.reason


@pytest.mark.parametrize("z", [0.5, 0.9, 1.3])
def test_depth_uncertainty_follows_seed_002_first_order(z):
    """Fronto-parallel TOB: each LED's depth error is Z'^2 dd / (f b') with dd = sqrt(2)
    sigma (two centroids); the origin averages three LEDs (sigma / sqrt(3)), and the
    weighted fit does a little better still, because the known size of the triangle is
    a monocular depth cue that the lateral coordinates carry."""
    cfg = PSVSConfig()
    sigma = 0.05
    T = make_pose(t=[0.0, 0.0, z])
    uv = project_pinhole(cfg, transform_points(T, TARGET.led_positions())).uv
    res = estimate_from_pixels(cfg, uv.reshape(-1, 2), sigma_px=sigma)
    assert res.found
    per_led = float(depth_error(cfg, z, np.sqrt(2) * sigma))
    zp = z + cfg.baseline_m / 2
    assert per_led == pytest.approx(zp**2 * np.sqrt(2) * sigma / (cfg.f_px * cfg.effective_baseline_m))
    cov = np.empty((3, 3, 3))
    for k in range(3):  # each pair's Jacobian (pair_geometry) through stereo.pair_covariance, as the candidate kernel does
        J = np.empty((3, 4))
        pair_geometry(*uv[0, k], *uv[1, k], cfg.pair_terms, np.empty(3), J)
        stereo.pair_covariance(J, sigma**2, sigma**2, cov[k])
    assert np.sqrt(cov[:, 2, 2]) == pytest.approx(np.full(3, per_led), rel=0.01)
    assert 0.75 * per_led / np.sqrt(3) < res.pose_sigma[2] <= per_led / np.sqrt(3)


def test_pose_covariance_matches_monte_carlo():
    cfg = PSVSConfig()
    T = make_pose(rot_z(0.7) @ rot_x(0.3), [0.02, 0.01, 0.7])
    uv = project_pinhole(cfg, transform_points(T, TARGET.led_positions())).uv
    rng = np.random.default_rng(1)
    sigma = 0.1
    d, cov = [], None
    for _ in range(1500):
        res = estimate_from_pixels(cfg, (uv + rng.normal(0, sigma, uv.shape)).reshape(-1, 2), sigma_px=sigma)
        assert res.found
        dR = res.T_cam_tob[:3, :3] @ T[:3, :3].T
        w = 0.5 * np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        d.append(np.r_[res.T_cam_tob[:3, 3] - T[:3, 3], w])
        cov = res.covariance
    ratio = np.std(d, axis=0) / np.sqrt(np.diag(cov))
    assert np.all((ratio > 0.85) & (ratio < 1.15)), ratio


def _dlt(cfg_cams, uvl, uvr):
    K = cfg_cams.K
    Ps = [K @ np.hstack([np.eye(3), -c[:, None]]) for c in (cfg_cams.centres_m["left"], cfg_cams.centres_m["right"])]
    X = cv2.triangulatePoints(Ps[0], Ps[1], uvl.T.astype(np.float64), uvr.T.astype(np.float64))
    return (X[:3] / X[3]).T


def _points(cfg, n=300):
    rng = np.random.default_rng(2)
    P = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.08, 0.08, n), rng.uniform(0.4, 1.3, n)])
    proj = project_pinhole(cfg, P)
    ok = proj.visible.all(axis=0)
    return P[ok], proj.uv[0, ok], proj.uv[1, ok]


def test_case2_reconstruction_equals_opencv_triangulation():
    cfg = PSVSConfig(case=2)
    P, uvl, uvr = _points(cfg)
    eq = reconstruct(cfg, uvl, uvr)
    assert np.abs(eq - _dlt(cfg, uvl, uvr)).max() < 1e-6
    assert np.abs(eq - P).max() < 1e-9


def test_case1_difference_to_opencv_is_the_refraction_terms():
    """Case 1's eqs. 12-14 carry the plate's m and l; OpenCV's triangulation of the same
    pixels with the virtual cameras of a PSVS without refraction (no plate) differs by
    exactly the reconstruction of the refraction-free equations."""
    cfg = PSVSConfig(case=1)
    no_plate = PSVSConfig(case=1, plate_thickness_m=0.0)
    P, uvl, uvr = _points(cfg)
    eq = reconstruct(cfg, uvl, uvr)
    assert np.abs(eq - _dlt(cfg, uvl, uvr)).max() < 1e-6  # same virtual cameras: same answer
    dlt_ideal = _dlt(no_plate, uvl, uvr)
    # (these pixels carry case 1's vertical disparity, which the two estimators treat differently)
    assert np.abs(dlt_ideal - reconstruct(no_plate, uvl, uvr)).max() < 1e-5
    diff = np.linalg.norm(eq - dlt_ideal, axis=1)
    print(f"case 1: refraction terms move reconstructed points by {diff.min() * 1e3:.2f}-{diff.max() * 1e3:.2f} mm "
          f"(m = {cfg.plate_centre_shift_m[0] * 1e3:.3f} mm, l = {cfg.plate_centre_shift_m[1] * 1e3:.3f} mm)")
    assert diff.min() > 1e-4  # far above the 1e-6 agreement: the terms matter
