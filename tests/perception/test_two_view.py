"""The calibrated general model (perception.two_view) against the geometry it stands for:
its rectified views are the ideal case-2 PSVS of eqs. 17-19, its projection the exact one of
a plate-free built PSVS, and it refuses malformed cameras with the project's ConfigError."""

import cv2
import numpy as np
import pytest

from psvs_sim.errors import ConfigError
from psvs_sim.geometry import invert_pose, make_pose, rot_z, transform_points
from psvs_sim.optics import PSVSConfig, project_exact
from psvs_sim.perception.two_view import GENERAL_MODEL, PAPER_MODEL, CalibratedPSVS, model_name, transform_covariance6

#: The realistic PSVS without a plate (tilted mirrors, lens distortion, sensor tilt): its
#: virtual pinholes are exact, so the model is known without a calibration.
THIN = PSVSConfig.realistic(plate_thickness_m=0.0, splitter_thickness_error_m=0.0)
POINTS = np.array([[0.02, -0.03, 0.7], [-0.05, 0.04, 1.2], [0.0, 0.0, 0.5], [0.03, 0.05, 0.9]])


@pytest.fixture(scope="module")
def model():
    return CalibratedPSVS.from_config(THIN)


def test_projection_is_the_exact_one_of_the_built_psvs(model):
    # Measured 2.8e-10 px: both are pinholes at the same virtual centres with the same lens.
    assert np.abs(model.project(POINTS) - project_exact(THIN, POINTS).uv).max() < 1e-9


def test_rectified_views_are_the_ideal_case2_psvs(model):
    """Each point's two images, rectified as left and as right pixels, are what eqs. 17-19
    give in the equivalent PSVS's frame: its left pinhole at (-B/2, 0, -B/2), the right one
    at (B/2, 0, -B/2), one f and principal point (measured 2.8e-10 px: the lens inverted
    to OpenCV's 1e-12 criterion)."""
    uv = project_exact(THIN, POINTS).uv
    left, _ = model.rectify(uv[0])
    _, right = model.rectify(uv[1])
    P = transform_points(invert_pose(model.T_cam_equivalent), POINTS)
    b2, f, (cx, cy) = model.baseline_m / 2, model.f_px, model.principal_point
    zc = P[:, 2] + b2
    assert np.abs(left - np.c_[f * (P[:, 0] + b2) / zc + cx, f * P[:, 1] / zc + cy]).max() < 1e-9
    assert np.abs(right - np.c_[f * (P[:, 0] - b2) / zc + cx, f * P[:, 1] / zc + cy]).max() < 1e-9
    assert np.array_equal(model.K, [[f, 0, cx], [0, f, cy], [0, 0, 1]])
    assert left.flags.c_contiguous and right.dtype == np.float64



def test_the_rectified_views_show_only_sensor_pixels_and_all_they_can(model):
    """Rectified with alpha 0: the border of each rectified view, sent back through the
    view's rotation and lens (OpenCV's forward projection, not the undistortion the model
    runs), lands on the sensor's pixel centres [0, W-1] x [0, H-1] and touches their edge
    (measured: 0.0011 px outside and 0.012 px inside, the nearest of each view)."""
    W, H = model.width_px, model.height_px
    t = np.linspace(0.0, 1.0, 41)
    border = np.r_[np.c_[t * (W - 1), 0 * t], np.c_[t * (W - 1), 0 * t + H - 1], np.c_[0 * t, t * (H - 1)], np.c_[0 * t + W - 1, t * (H - 1)]]
    f, (cx, cy) = model.f_px, model.principal_point
    rays = np.c_[(border - (cx, cy)) / f, np.ones(len(border))]
    R1, R2, _, _ = model._rectification
    for R, K, dist in ((R1, model.K_left, model.dist_left), (R2, model.K_right, model.dist_right)):
        uv = cv2.projectPoints(rays @ R, np.zeros(3), np.zeros(3), K, dist)[0].reshape(-1, 2)
        inside = np.r_[uv[:, 0], W - 1 - uv[:, 0], uv[:, 1], H - 1 - uv[:, 1]]
        assert inside.min() > -0.005 and abs(inside.min()) < 0.04

def test_the_baseline_is_the_distance_of_the_virtual_centres(model):
    poses = THIN.virtual_camera_poses()
    assert model.baseline_m == pytest.approx(np.linalg.norm(poses["right"][:3, 3] - poses["left"][:3, 3]), rel=1e-12)
    assert model.equivalent.baseline_m == model.baseline_m and model.equivalent.case == 2
    assert model.equivalent.plate_thickness_m == 0.0


def test_an_ideal_psvs_is_its_own_equivalent():
    """No tilt, no distortion, no plate: the rectification is the identity, so pixels stay
    where they are and the equivalent's frame is the camera frame (to rounding: 3e-14 px)."""
    ideal = PSVSConfig(plate_thickness_m=0.0)
    m = CalibratedPSVS.from_config(ideal)
    uv = np.array([[100.0, 200.0], [300.5, 10.25]])
    left, right = m.rectify(uv)
    assert np.abs(left - uv).max() < 1e-12 and np.abs(right - uv).max() < 1e-12
    assert np.abs(np.r_[m.rectify(uv[:1])] - uv[:1]).max() < 1e-12  # one pixel too
    assert np.abs(m.T_cam_equivalent - np.eye(4)).max() < 1e-12
    assert np.abs(m.to_camera(POINTS) - POINTS).max() < 1e-12
    assert m.f_px == pytest.approx(ideal.f_px, rel=1e-12) and m.principal_point == pytest.approx(ideal.principal_point, abs=1e-9)


def test_the_design_is_what_perception_reads(model):
    """Image size, k, hand-eye and the housing's distances are the drawing's."""
    d = THIN.nominal()
    assert (model.width_px, model.height_px, model.k) == (d.width_px, d.height_px, d.k)
    assert np.array_equal(model.T_flange_cam, d.T_flange_cam)
    eq = model.equivalent
    assert (eq.width_px, eq.height_px, eq.k, eq.pixel_pitch_m) == (d.width_px, d.height_px, d.k, d.pixel_pitch_m)
    assert (eq.splitter_distance_m, eq.mirror3_distance_m) == (d.splitter_distance_m, d.mirror3_distance_m)
    assert np.array_equal(eq.T_flange_cam, d.T_flange_cam)


def test_rectify_of_no_pixels(model):
    left, right = model.rectify(np.zeros((0, 2)))
    assert left.shape == right.shape == (0, 2)


def test_a_file_round_trip_keeps_the_model(model):
    back = CalibratedPSVS.from_dict(model.to_dict())
    for name in ("K_left", "dist_left", "K_right", "dist_right", "T_cam_left", "T_cam_right"):
        assert np.array_equal(getattr(back, name), getattr(model, name)), name
    assert back.design == model.design


def test_a_malformed_file_is_refused(model):
    with pytest.raises(ConfigError, match="psvs.json: the general model must be a mapping"):
        CalibratedPSVS.from_dict([1, 2], where="psvs.json")
    d = model.to_dict()
    del d["dist_right"], d["T_cam_left"]
    with pytest.raises(ConfigError, match=r"calibration: the general model lacks \['dist_right', 'T_cam_left'\]"):
        CalibratedPSVS.from_dict(d)


def _cameras(**change):
    m = CalibratedPSVS.from_config(THIN)
    kw = {n: getattr(m, n) for n in ("K_left", "dist_left", "K_right", "dist_right", "T_cam_left", "T_cam_right")}
    return CalibratedPSVS(THIN.nominal(), **{**kw, **change})


@pytest.mark.parametrize("n", [4, 5, 8, 12, 14])
def test_each_opencv_distortion_length_is_taken(n):
    m = _cameras(dist_left=np.zeros(n), dist_right=np.zeros(n))
    assert m.dist_left.shape == (n,) and not m.dist_right.flags.writeable


@pytest.mark.parametrize("name, value, message", [
    ("K_left", np.eye(2), r"K_left has shape \(2, 2\)"),
    ("K_right", np.eye(4), r"K_right has shape \(4, 4\)"),
    ("T_cam_right", np.eye(3), r"T_cam_right has shape \(3, 3\)"),
    ("dist_left", np.zeros(6), r"dist_left has shape \(6,\)"),
    ("dist_right", np.zeros((1, 5)), r"dist_right has shape \(1, 5\)"),
    ("T_cam_left", np.full((4, 4), np.nan), "T_cam_left has a non-finite entry"),
    ("dist_right", np.r_[np.inf, np.zeros(4)], "dist_right has a non-finite entry"),
])
def test_malformed_cameras_are_refused(name, value, message):
    with pytest.raises(ConfigError, match=message):
        _cameras(**{name: value})


@pytest.mark.parametrize("offset, seen", [([-0.1, 0.0, 0.0], r"\[-0\.1 +0\. +0\. *\]"), ([0.0, 0.1, 0.0], r"\[0\. +0\.1 +0\. *\]"),
                                          ([0.0, 0.0, 0.0], r"\[0\. +0\. +0\.\]")])
def test_the_right_camera_must_be_to_the_right(offset, seen):
    """To the left of, above or on the left camera: no PSVS, and the message gives the
    right camera's position in the left one's frame."""
    left = make_pose(np.eye(3), [-0.05, 0.0, -0.05])
    with pytest.raises(ConfigError, match=r"right camera must lie to the \+X side of the left one, got " + seen):
        _cameras(T_cam_left=left, T_cam_right=left @ make_pose(np.eye(3), offset))


def test_a_model_is_immutable_and_equal_only_to_itself(model):
    """Perception remembers what it derives from a model by the object (stereo._PerConfig):
    its fields cannot be reassigned, and it hashes and compares by identity (its arrays
    have no single truth value)."""
    with pytest.raises(AttributeError):
        model.K_left = np.eye(3)
    twin = CalibratedPSVS.from_config(THIN)
    assert model == model and model != twin and len({model, twin}) == 2


def test_model_names():
    assert model_name(CalibratedPSVS.from_config(THIN)) == GENERAL_MODEL and model_name(THIN.nominal()) == PAPER_MODEL


def test_a_covariance_in_a_rotated_frame():
    """A quarter turn about Z: x becomes y and y becomes -x, in the translation and the
    rotation-vector blocks alike, their cross terms with them."""
    C = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    C[0, 3] = C[3, 0] = 0.5
    C[1, 5] = C[5, 1] = 0.25
    out = transform_covariance6(make_pose(rot_z(np.pi / 2)), C)
    want = np.diag([2.0, 1.0, 3.0, 5.0, 4.0, 6.0])
    want[1, 4] = want[4, 1] = 0.5
    want[0, 5] = want[5, 0] = -0.25
    assert np.abs(out - want).max() < 1e-12
