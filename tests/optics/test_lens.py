"""The lens and tilted-sensor kernel on its own: each coefficient and the tilt against
cv2.projectPoints (the 14-coefficient model), a skewed K against K applied by NumPy, the
sensor's edges exactly, and the fold of the radial map against the roots of its slope."""

import math

import cv2
import numpy as np
import pytest

from psvs_sim.optics import lens

K = np.array([[1627.6, 0.0, 319.5], [0.0, 1610.3, 239.5], [0.0, 0.0, 1.0]])
K_SKEW = np.array([[1627.6, 3.7, 319.5], [0.0, 1610.3, 239.5], [0.0, 0.0, 1.0]])


def _rays():
    """Rays off the axis both ways in x and y (|x|, |y| up to 0.3: every term is large), and
    on the axes (x = 0 or y = 0 exactly)."""
    x, y = np.meshgrid([-0.3, -0.21, -0.1, 0.0, 0.07, 0.16, 0.25], [-0.22, -0.1, 0.0, 0.05, 0.18, 0.3])
    return np.column_stack([x.ravel(), y.ravel(), np.ones(x.size)]) * 0.7  # dz = 0.7: x = dx / dz


def _kernel(Kmat, dist, tilt, rays, ahead=True, u_hi=1e9, v_hi=1e9):
    M = lens.tilt_matrix(*tilt)
    out = [lens.lens_pixel(Kmat, np.asarray(dist, float), M, *r, ahead, u_hi, v_hi) for r in rays]
    return np.array([o[:2] for o in out]), np.array([o[2] for o in out])


def _opencv(Kmat, dist, tilt, rays):
    coeffs = lens.opencv_coefficients(dist, tilt)
    return cv2.projectPoints(rays, np.zeros(3), np.zeros(3), Kmat, coeffs)[0].reshape(-1, 2)


@pytest.mark.parametrize("dist, tilt", [
    ((-0.3, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0)),
    ((0.0, 0.4, 0.0, 0.0, 0.0), (0.0, 0.0)),
    ((0.0, 0.0, 0.0, 0.0, -0.9), (0.0, 0.0)),
    ((0.0, 0.0, 0.02, 0.0, 0.0), (0.0, 0.0)),
    ((0.0, 0.0, 0.0, -0.03, 0.0), (0.0, 0.0)),
    ((0.0, 0.0, 0.0, 0.0, 0.0), (0.2, 0.0)),
    ((0.0, 0.0, 0.0, 0.0, 0.0), (0.0, -0.25)),
    ((-0.2, 0.15, 1e-2, -8e-3, -0.05), (0.15, 0.1)),
])
def test_each_coefficient_and_the_tilt_are_opencvs(dist, tilt):
    """Each distortion coefficient alone, each tilt angle alone (large: their second-order
    terms show) and all together, against cv2.projectPoints with the same 14 coefficients;
    measured agreement 2.3e-13 px (4 ulp of u ~ 300 px: the two evaluate the same
    polynomial in another order)."""
    rays = _rays()
    uv, _ = _kernel(K, dist, tilt, rays)
    assert np.abs(uv - _opencv(K, dist, tilt, rays)).max() < 7e-13


def test_a_skewed_K_applies_as_K_times_the_sensor_point():
    """OpenCV ignores K's skew, so the truth is the distorted, tilted normalised point of
    cv2.projectPoints with K = I, then u = K (x'', y'', 1) by NumPy (K[0, 1] x'' ... )."""
    dist, tilt, rays = (-0.2, 0.15, 1e-2, -8e-3, -0.05), (0.15, 0.1), _rays()
    xy = _opencv(np.eye(3), dist, tilt, rays)
    expect = (np.column_stack([xy, np.ones(len(xy))]) @ K_SKEW.T)[:, :2]
    uv, _ = _kernel(K_SKEW, dist, tilt, rays)
    assert np.abs(uv - expect).max() < 7e-13  # measured 2.3e-13 px, as above


def test_tilt_matrix_of_no_tilt_is_the_identity_and_of_a_tilt_has_its_rows():
    """M(0) = I; M(tau) = [[R22, 0, -R02], [0, R22, -R12], [0, 0, 1]] R with
    R = Ry(tau_y) Rx(tau_x) built here from SciPy-free elementary rotations; the last row
    of M is R's."""
    assert np.array_equal(lens.tilt_matrix(0.0, 0.0), np.eye(3))
    tx, ty = 0.3, -0.2
    Rx = np.array([[1, 0, 0], [0, math.cos(tx), math.sin(tx)], [0, -math.sin(tx), math.cos(tx)]])
    Ry = np.array([[math.cos(ty), 0, -math.sin(ty)], [0, 1, 0], [math.sin(ty), 0, math.cos(ty)]])
    R = Ry @ Rx
    P = np.array([[R[2, 2], 0, -R[0, 2]], [0, R[2, 2], -R[1, 2]], [0, 0, 1]])
    assert np.allclose(lens.tilt_matrix(tx, ty), P @ R, rtol=0, atol=1e-15)
    assert np.allclose(lens.tilt_matrix(tx, ty)[2], R[2], rtol=0, atol=1e-15)


def test_opencv_coefficients_are_in_opencvs_order():
    c = lens.opencv_coefficients((1.0, 2.0, 3.0, 4.0, 5.0), (6.0, 7.0))
    assert c.tolist() == [1, 2, 3, 4, 5, 0, 0, 0, 0, 0, 0, 0, 6, 7] and c.dtype == np.float64


def test_no_ray_has_no_pixel():
    u, v, on = lens.lens_pixel(K, np.zeros(5), np.eye(3), 0.1, 0.2, 1.0, False, 639.5, 479.5)
    assert math.isnan(u) and math.isnan(v) and on is False


@pytest.mark.parametrize("edge", ["left", "right", "top", "bottom"])
def test_the_sensor_edges_are_on_it_and_a_hair_beyond_is_not(edge):
    """With no distortion and no tilt the kernel is u = fx x + cx: with fx = 2, cx = cy = 0.5
    the rays x = -0.5 and x = 1.5 land on u = -0.5 and u = 3.5 exactly (binary fractions),
    the edges of a 4 x 4 sensor (u_hi = v_hi = 3.5); 1e-9 further out is off it."""
    Kb = np.array([[2.0, 0.0, 0.5], [0.0, 2.0, 0.5], [0.0, 0.0, 1.0]])
    at = {"left": (-0.5, 0.5), "right": (1.5, 0.5), "top": (0.5, -0.5), "bottom": (0.5, 1.5)}[edge]
    out = np.array({"left": (-1, 0), "right": (1, 0), "top": (0, -1), "bottom": (0, 1)}[edge]) * 1e-9
    u, v, on = lens.lens_pixel(Kb, np.zeros(5), np.eye(3), at[0], at[1], 1.0, True, 3.5, 3.5)
    assert on and (u, v) == (2 * at[0] + 0.5, 2 * at[1] + 0.5)
    assert not lens.lens_pixel(Kb, np.zeros(5), np.eye(3), at[0] + out[0], at[1] + out[1], 1.0, True, 3.5, 3.5)[2]


def _first_fold(k1, k2, k3):
    """The smallest r > 0 where d r_d / d r = 1 + 3 k1 s + 5 k2 s^2 + 7 k3 s^3 (s = r^2)
    vanishes: NumPy's roots of the cubic in s."""
    s = np.roots([7 * k3, 5 * k2, 3 * k1, 1.0])
    s = s[(abs(s.imag) < 1e-12) & (s.real > 0)].real
    return math.sqrt(s.min())


@pytest.mark.parametrize("dist", [(-4.0, 0.0, 0.0, 0.0, 0.0), (-2.0, -8.0, 0.0, 0.0, 0.0),
                                  (-1.0, 0.0, 0.0, 0.0, -120.0), (-5.0, 20.0, 0.0, 0.0, -40.0)])
def test_the_fold_is_the_first_zero_of_the_slope(dist):
    """Radial maps that peak before their image reaches r_edge = 0.25: the fold is the first
    sample at or past the slope's first root, the samples 1e-4 r_edge = 2.5e-5 apart (as
    documented): the fold is a whole multiple of 2.5e-5 (to rounding)."""
    r_edge = 0.25
    k1, k2, _, _, k3 = dist
    root = _first_fold(k1, k2, k3)
    r = np.linspace(0, root, 50)
    assert (r * (1 + r**2 * (k1 + r**2 * (k2 + r**2 * k3)))).max() < r_edge  # the image peaks short of the edge
    fold = lens.radial_fold(dist, r_edge)
    assert root <= fold < root + 2.5e-5
    assert abs(fold / 2.5e-5 - round(fold / 2.5e-5)) < 1e-9


def test_a_fold_counts_when_the_image_dips_and_then_reaches_the_corner():
    """k1 = -5, k3 = 60: the slope 1 - 15 s + 420 s^3 (s = r^2) is negative between r = 0.287
    and 0.366 (r_d peaks at 0.178, dips, then rises) and r_d reaches r_edge = 0.25 only
    after, at r = 0.47: the image folds before the corner, at the slope's first root."""
    dist, r_edge = (-5.0, 0.0, 0.0, 0.0, 60.0), 0.25
    root = _first_fold(-5.0, 0.0, 60.0)
    r = np.linspace(0.0, 2 * r_edge, 20001)
    rd = r * (1 - 5 * r**2 + 60 * r**6)
    assert root == pytest.approx(0.2867, abs=1e-4) and rd[r <= root].max() < r_edge <= rd.max()  # by NumPy
    fold = lens.radial_fold(dist, r_edge)
    assert root <= fold < root + 2.5e-5


def test_a_slope_of_exactly_zero_is_a_fold():
    """Samples 2^-16 apart (2 r_edge = 20000 / 65536) and k1 = -64/3: at r = 1/8 the slope
    1 + r^2 (3 k1) is exactly 0 in doubles (3 k1 rounds to -64), the map stops increasing."""
    assert lens.radial_fold((-64 / 3, 0.0, 0.0, 0.0, 0.0), 10000 / 65536) == 0.125


def test_a_fold_beyond_the_sensors_image_does_not_count():
    """k1 = -2: r_d = r (1 - 2 r^2) reaches r_edge = 0.25 at r = 0.31 while increasing and
    peaks only at 1/sqrt(6) = 0.408 (inside the sampled 2 r_edge = 0.5): one-to-one over the
    sensor. Without distortion likewise."""
    root = _first_fold(-2.0, 0.0, 0.0)
    assert root == pytest.approx(1 / math.sqrt(6), rel=1e-12) and root < 0.5
    assert lens.radial_fold((-2.0, 0.0, 0.0, 0.0, 0.0), 0.25) is None
    assert lens.radial_fold((0.0, 0.0, 0.0, 0.0, 0.0), 0.25) is None
    assert lens.radial_fold((0.3, 0.1, 0.0, 0.0, 0.02), 0.25) is None


def test_a_fold_where_the_image_just_reaches_the_corner_does_not_count():
    """k1 = -3: r_d = r (1 - 3 r^2) peaks at r = 1/3 with r_d = 2/9; with r_edge = 2/9 as the
    sampled peak itself (0.22222222222222224, found by search: the sample at r = 1/3 is
    then the only one at or above r_edge, and equal to it) the image reaches the corner at
    its peak: one-to-one over the sensor."""
    r_edge = 0.22222222222222224
    r = np.linspace(0.0, 2 * r_edge, 20001)
    rd = r * (1 - 3 * r**2)
    assert rd.max() == r_edge and (rd >= r_edge).sum() == 1  # the construction, by NumPy
    assert lens.radial_fold((-3.0, 0.0, 0.0, 0.0, 0.0), r_edge) is None


def test_k3_decides_whether_the_image_reaches_the_corner_before_the_fold():
    """k1 = -2, k3 = 2: the slope 1 - 6 s + 14 s^3 (s = r^2) first vanishes at r = 0.4246,
    where r_d = 0.2765 > r_edge = 0.274: the corner is reached first, one-to-one. Without
    k3 (r (1 - 2 r^2) peaks at 0.2722) or with -k3 (0.2688) the image stops short of the
    corner and folds at 0.4246."""
    root = _first_fold(-2.0, 0.0, 2.0)
    assert root == pytest.approx(0.4246, abs=1e-4)
    assert root * (1 - 2 * root**2 + 2 * root**6) == pytest.approx(0.2765, abs=1e-4)
    assert lens.radial_fold((-2.0, 0.0, 0.0, 0.0, 2.0), 0.274) is None
    assert lens.radial_fold((-2.0, 0.0, 0.0, 0.0, 0.0), 0.274) == pytest.approx(1 / math.sqrt(6), abs=2.8e-5)


def test_an_image_that_never_reaches_the_corner_folds_at_its_largest_radius():
    """k1 = -4.48, k2 = 9.472 (k1 r_edge^2 = -0.28, k2 r_edge^4 = 0.037 at r_edge = 0.25): the
    slope 1 + 3 k1 s + 5 k2 s^2 never vanishes (9 k1^2 < 20 k2) but r_d(2 r_edge) =
    0.5 (1 - 1.12 + 0.592) = 0.236 < r_edge: the corner has no ray; reported at the largest
    sampled radius, where r_d is largest."""
    k1, k2 = -4.48, 9.472
    assert 9 * k1**2 < 20 * k2
    assert 0.5 * (1 + k1 * 0.25 + k2 * 0.0625) == pytest.approx(0.236, abs=1e-12)
    assert lens.radial_fold((k1, k2, 0.0, 0.0, 0.0), 0.25) == 0.5
