"""Build tolerances: virtual cameras by reflection (a tilt t turns a view by 2t), the exact
projection of a built PSVS against an independent ray trace, the lens against OpenCV,
the drawing unchanged by zero tolerances, and the bad-input errors."""

import json
import math

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim.errors import ConfigError
from psvs_sim.geometry import theta_u
from psvs_sim.optics import PSVSConfig, project_exact, project_pinhole
from psvs_sim.optics.config import N_RIGHT, N_SPLITTER, TOLERANCES
from psvs_sim.optics.refraction import trace_plate

from test_projection import distance_to_line, reflect, scene_points

T_MRAD = 0.7e-3


@pytest.mark.parametrize("mirror, view", [("mirror2", "left"), ("splitter", "left"), ("mirror3", "right"), ("mirror4", "right")])
@pytest.mark.parametrize("axis", [0, 1])
def test_a_mirror_tilt_of_t_turns_its_view_by_2t(mirror, view, axis):
    """Two plane mirrors at an angle t make a rotation by 2 t (about their line of
    intersection): the tilted mirror's view turns by 2 t, the other view not at all."""
    tilt = [0.0, 0.0]
    tilt[axis] = T_MRAD
    c = PSVSConfig(**{f"{mirror}_tilt_rad": tuple(tilt)})
    poses = c.virtual_camera_poses()
    angle = np.linalg.norm(theta_u(poses[view][:3, :3]))
    assert angle == pytest.approx(2 * T_MRAD, rel=1e-9)
    if mirror != "splitter":  # the splitter is in both views (the right one only by refraction)
        other = "right" if view == "left" else "left"
        assert np.linalg.norm(theta_u(poses[other][:3, :3])) < 1e-15
    if axis == 0:  # about the camera's Y axis: the view turns in the X-Z plane
        axis_vec = theta_u(poses[view][:3, :3]) / angle
        assert abs(abs(axis_vec[1]) - 1.0) < 1e-9


def test_the_left_view_of_a_tilted_mirror_moves_a_far_point_by_f_tan_2t():
    """A point far along the axis (1 km) moves in the left view by f tan(2 t) pixels."""
    c0, c = PSVSConfig(), PSVSConfig(mirror2_tilt_rad=(T_MRAD, 0.0))
    far = np.array([[0.0, 0.0, 1000.0]])
    du = project_exact(c, far).uv[0, 0, 0] - project_exact(c0, far).uv[0, 0, 0]
    assert abs(du) == pytest.approx(c.f_px * math.tan(2 * T_MRAD), rel=2e-4)  # 1 km: parallax b/2 / 1 km ~ 1e-4 rel


def _tilted(n0, u, tilt):
    """Independent of psvs_sim.optics.tolerances: SciPy's rotations."""
    R = Rotation.from_rotvec(np.array([0.0, tilt[0], 0.0])) * Rotation.from_rotvec(np.asarray(u) * tilt[1])
    return R.apply(n0)


def test_exact_pixels_of_a_built_psvs_trace_back_through_its_mirrors():
    """Independent truth: undistort the exact pixel with OpenCV (the lens and sensor tilt),
    then trace the ray through the mirrors and the plate as built (SciPy-tilted normals,
    offset centres, thicker plate): it passes through the point."""
    c = PSVSConfig.realistic()
    m1, m2, m3, m4 = c.mirrors
    n1 = _tilted(N_SPLITTER, m1.axis_u, c.splitter_tilt_rad)
    n2, p2 = _tilted(N_SPLITTER, m2.axis_u, c.mirror2_tilt_rad), m2.centre + c.mirror2_offset_m * N_SPLITTER
    n3, p3 = _tilted(N_RIGHT, m3.axis_u, c.mirror3_tilt_rad), m3.centre + c.mirror3_offset_m * N_RIGHT
    n4, p4 = _tilted(N_RIGHT, m4.axis_u, c.mirror4_tilt_rad), m4.centre + c.mirror4_offset_m * N_RIGHT
    pts = scene_points(40)
    ex = project_exact(c, pts)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
    rays = [np.c_[cv2.undistortPoints(ex.uv[v].reshape(-1, 1, 2), c.K, c.opencv_distortion, None, None, None, crit).reshape(-1, 2),
                  np.ones(len(pts))] for v in (0, 1)]
    worst = 0.0
    for i, P in enumerate(pts):
        hit, d1 = reflect(np.zeros(3), rays[0][i], n1, m1.centre)
        hit, d2 = reflect(hit, d1, n2, p2)
        worst = max(worst, distance_to_line(P, hit, d2))
        d = rays[1][i] / np.linalg.norm(rays[1][i])
        _, exit_, _ = trace_plate(d[None], n1, c.plate_thickness_m + c.splitter_thickness_error_m, c.plate_index, m1.centre)
        hit, d3 = reflect(exit_[0], d, n3, p3)
        hit, d4 = reflect(hit, d3, n4, p4)
        worst = max(worst, distance_to_line(P, hit, d4))
    assert worst < 1e-9  # undistortion converged to 1e-15 in normalised units: ~1e-15 m at 1 m


def test_the_lens_model_is_opencvs():
    """project_pinhole's lens and sensor tilt against cv2.projectPoints with the same 14
    coefficients, both views (each virtual camera's pose as rvec, tvec)."""
    c = PSVSConfig.realistic(lens_distortion=(-0.2, 0.15, 1e-3, -8e-4, -0.05), sensor_tilt_rad=(0.01, -0.02))
    pts = scene_points(100)
    ph = project_pinhole(c, pts)
    for v, T in enumerate(c.virtual_camera_poses().values()):
        R = T[:3, :3].T
        ref, _ = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], -R @ T[:3, 3], c.K, c.opencv_distortion)
        assert np.abs(ph.uv[v] - ref.reshape(-1, 2)).max() < 1e-9


def test_zero_tolerances_are_the_drawing():
    """A PSVS with every tolerance zero is today's ideal PSVS: same object, same projection
    bit for bit; the general (built) code path with a vanishing tolerance gives the same
    pixels to 1e-9 px (the reflections reduce to the drawing's translations)."""
    c0 = PSVSConfig()
    assert c0.is_ideal and c0.nominal() is c0 and PSVSConfig(**TOLERANCES) == c0
    pts = scene_points(100)
    ref = project_exact(c0, pts)
    assert np.array_equal(project_exact(PSVSConfig(**TOLERANCES), pts).uv, ref.uv, equal_nan=True)
    eps = PSVSConfig(mirror2_offset_m=1e-300)  # non-zero: the built path, with no physical change
    assert eps.has_tolerances
    for a, b in ((project_exact(eps, pts), ref), (project_pinhole(eps, pts), project_pinhole(c0, pts))):
        assert np.abs(a.uv - b.uv).max() < 1e-9 and np.array_equal(a.visible, b.visible)
    assert PSVSConfig.realistic().nominal() == c0


def test_a_version_1_file_reads_as_the_drawing(tmp_path):
    path = PSVSConfig(baseline_m=0.098).save(tmp_path / "v2.json")
    doc = json.loads(path.read_text())
    doc["schema_version"] = 1
    doc["config"] = {k: v for k, v in doc["config"].items() if k not in TOLERANCES}
    (tmp_path / "v1.json").write_text(json.dumps(doc))
    back = PSVSConfig.load(tmp_path / "v1.json")
    assert back.is_ideal and back == PSVSConfig(baseline_m=0.098)
    real = PSVSConfig.realistic()
    assert PSVSConfig.load(real.save(tmp_path / "real.json")) == real


def test_tolerances_that_turn_the_views_apart_are_refused():
    """Mirrors (3) and (4) tilted 2.9 deg the opposite ways about Y make 5.8 deg between
    them and turn the right view by 11.6 deg: toward -u, the point on the axis at 0.5 m
    (nominally at u = 319.5 - 1627.6 * 0.05 / 0.55 = 171) moves about 1627.6 tan(11.6 deg)
    = 334 px, off the sensor; toward +u it stays on it at every checked depth."""
    t = math.radians(2.9)
    PSVSConfig(mirror3_tilt_rad=(t, 0.0), mirror4_tilt_rad=(-t, 0.0))
    with pytest.raises(ConfigError, match=r"mirror3_tilt_rad.*mirror4_tilt_rad.*right view.*0\.5 m.*no longer share a field of view"):
        PSVSConfig(mirror3_tilt_rad=(-t, 0.0), mirror4_tilt_rad=(t, 0.0))
    with pytest.raises(ConfigError, match="mirror2_tilt_rad.*3 deg"):
        PSVSConfig(mirror2_tilt_rad=(0.06, 0.0))


def test_a_distortion_that_folds_the_image_is_refused():
    """r_d = r (1 + k1 r^2) peaks at r = 1/sqrt(-3 k1). With k1 = -4 the peak is at 0.289,
    where r_d = 0.192 has not reached the sensor corner (400 px / 1627.6 px = 0.246): the
    corner pixels have no ray and inner ones two, refused. With k1 = -1, r_d reaches the
    corner at r = 0.264 while still increasing (slope 0.79): accepted."""
    PSVSConfig(lens_distortion=(-1.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match=r"lens_distortion.*folds the image.*0\.288"):
        PSVSConfig(lens_distortion=(-4.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match="splitter_thickness_error_m"):
        PSVSConfig(splitter_thickness_error_m=-0.004)
