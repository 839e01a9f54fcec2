"""Refraction in the beam splitter: eqs. 9-11 against independent ray traces."""

import math

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.optics import refraction

N45 = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)


def test_snell_eq9_hand_values():
    # sin(theta_r) = sin(45 deg) / 1.5 = 0.471405 -> 28.1255 deg
    assert math.degrees(refraction.snell_angle(math.pi / 4, 1.5)) == pytest.approx(28.125505, abs=1e-6)
    assert refraction.snell_angle(0.3, 1.0) == pytest.approx(0.3, abs=1e-15)
    with pytest.raises(InvalidInputError, match="total internal reflection"):
        refraction.snell_angle(1.2, 1.0, n_air=1.5)


def test_eq10_matches_design_figure_and_axial_ray_trace():
    """m from eq. 10 equals the perpendicular offset of the exactly traced axial ray (1e-12)."""
    for d, n in [(0.003, 1.5), (0.003, 1.5168), (0.001, 1.8), (0.006, 1.33)]:
        m = refraction.lateral_displacement(d, math.pi / 4, n)
        entry, exit_, inside = refraction.trace_plate([[0.0, 0.0, 1.0]], N45, d, n, (0.0, 0.0, 0.04))
        # exit ray is parallel to the axis: its offset from the axis is (x, y) of the exit point
        assert abs(exit_[0, 0] - m) < 1e-12 and abs(exit_[0, 1]) < 1e-15
        assert np.allclose(inside[0] @ N45, math.cos(refraction.snell_angle(math.pi / 4, n)), atol=1e-15)
    assert refraction.lateral_displacement(0.003, math.pi / 4, 1.5) == pytest.approx(0.98743e-3, abs=1e-8)


def test_eq11_design_value_and_normal_incidence_limit():
    assert refraction.axial_shift_eq11(0.003, math.pi / 4, 1.5) == pytest.approx(1.1339e-3, abs=1e-7)
    # phi1 -> 90 deg (normal incidence): the classic apparent-depth shift d (1 - 1/n)
    assert refraction.axial_shift_eq11(0.003, 1e-6, 1.5) == pytest.approx(0.003 * (1 - 1 / 1.5), rel=1e-9)
    assert refraction.axial_shift_eq11(0.003, math.pi / 4, 1.0) == pytest.approx(0.0, abs=1e-18)


def test_traced_fans_converge_at_coddington_foci():
    """Thin fans around the axial ray converge where Coddington's equations for two flat
    surfaces put the sagittal and tangential images: shifted along the ray by
    L (cos(th - thr) - 1/n) and L (cos(th - thr) - cos^2 th / (n cos^2 thr)), L = d / cos thr.
    Eq. 11 lies between the two: the plate is astigmatic and eq. 11 is a first-order model."""
    d, n, th = 0.003, 1.5, math.pi / 4
    thr = refraction.snell_angle(th, n)
    L = d / math.cos(thr)
    expect = {
        "sagittal": L * (math.cos(th - thr) - 1 / n),
        "tangential": L * (math.cos(th - thr) - math.cos(th) ** 2 / (n * math.cos(thr) ** 2)),
    }
    eps = np.linspace(-1e-4, 1e-4, 11)
    fans = {
        "tangential": np.column_stack([eps, 0 * eps, np.ones_like(eps)]),
        "sagittal": np.column_stack([0 * eps, eps, np.ones_like(eps)]),
    }
    for kind, v in fans.items():
        entry, exit_, _ = refraction.trace_plate(v, N45, d, n, (0, 0, 0.04))
        z = refraction.convergence_point(exit_, v)[2]
        assert z == pytest.approx(expect[kind], abs=2e-9), kind
    assert expect["sagittal"] < refraction.axial_shift_eq11(d, th, n) < expect["tangential"]
    assert expect["sagittal"] == pytest.approx(0.98742e-3, abs=1e-8)
    assert expect["tangential"] == pytest.approx(1.797351e-3, abs=1e-9)


def test_convergence_point_recovers_a_common_point():
    rng = np.random.default_rng(1)
    c = np.array([0.01, -0.02, 0.3])
    u = rng.normal(size=(20, 3))
    p = c + u * rng.uniform(-2, 2, size=(20, 1))
    assert np.allclose(refraction.convergence_point(p, u), c, atol=1e-12)
    with pytest.raises(InvalidInputError, match="parallel"):
        refraction.convergence_point(p[:5], np.tile([0, 0, 1.0], (5, 1)))


def test_refract_is_snell_in_vector_form():
    v = np.array([[math.sin(0.4), 0.0, math.cos(0.4)]])
    t = refraction.refract(v, np.array([0.0, 0.0, 1.0]), 1 / 1.7)
    assert math.sin(math.acos(t[0, 2])) * 1.7 == pytest.approx(math.sin(0.4), rel=1e-13)
    assert np.linalg.norm(t[0]) == pytest.approx(1.0, rel=1e-15)
    with pytest.raises(InvalidInputError):
        refraction.refract(-v, np.array([0.0, 0.0, 1.0]), 0.5)
    with pytest.raises(InvalidInputError, match="index"):
        refraction.lateral_displacement(0.003, 0.7, 0.9)


def test_snell_at_the_ends_of_its_domain():
    """Grazing incidence into the same index refracts to grazing (s = 1 exactly, no total
    reflection); incidence is accepted over [-90, 90] deg and refused beyond; n_air is 1 by
    default."""
    assert refraction.snell_angle(math.pi / 2, 1.0) == math.pi / 2
    assert refraction.snell_angle(-math.pi / 2, 1.0) == -math.pi / 2
    for th in (-1.2, 1.2, 1.5):
        assert refraction.snell_angle(th, 1.5) == pytest.approx(math.asin(math.sin(th) / 1.5), rel=1e-15)
    assert refraction.snell_angle(0.5, 1.5) == refraction.snell_angle(0.5, 1.5, 1.0)
    assert refraction.snell_angle(0.5, 1.5, 1.2) == pytest.approx(math.asin(1.2 * math.sin(0.5) / 1.5), rel=1e-15)
    for th in (-1.6, 1.6, math.pi):
        with pytest.raises(InvalidInputError, match="theta_i must lie"):
            refraction.snell_angle(th, 1.5)
    for kw, name in (({"n_glass": 0.0}, "n_glass"), ({"n_glass": 1.5, "n_air": 0.0}, "n_air")):
        with pytest.raises(InvalidInputError, match=name):
            refraction.snell_angle(0.3, **kw)


def test_no_plate_and_no_index_step_shift_nothing():
    """A plate of zero thickness, or of the index of air, neither displaces nor shifts a ray;
    a negative thickness or an index below 1 is refused."""
    assert refraction.lateral_displacement(0.0, math.pi / 4, 1.5) == 0.0
    assert abs(refraction.lateral_displacement(0.003, math.pi / 4, 1.0)) < 1.5e-18  # measured 4.7e-19: sin(th - asin(sin th))
    assert refraction.axial_shift_eq11(0.0, math.pi / 4, 1.5) == 0.0
    for call in (lambda: refraction.lateral_displacement(-1e-3, 0.7, 1.5), lambda: refraction.axial_shift_eq11(-1e-3, 0.7, 1.5)):
        with pytest.raises(InvalidInputError, match="thickness"):
            call()
    with pytest.raises(InvalidInputError, match="index"):
        refraction.axial_shift_eq11(0.003, 0.7, 0.99)


def test_eq11_is_refused_at_normal_incidence_where_tan_phi1_diverges():
    """phi1 = 90 deg - theta_i: at theta_i = 0 (phi1 = 90 deg) tan(phi1) is infinite and eq. 11
    a 0 x inf form (its limit d (1 - 1/n) is taken just beside it, above); at grazing
    incidence (theta_i = 90 deg, phi1 = 0) it is finite: d / cos(theta_r) (1 - sin theta_r)
    with sin theta_r = 1/n, 3 mm (1 - 2/3) / sqrt(5/9) = 1.3416 mm."""
    with pytest.raises(InvalidInputError, match=r"axial_shift_eq11: theta_i = 0 \(normal incidence"):
        refraction.axial_shift_eq11(0.003, 0.0, 1.5)
    expect = 0.003 * (1 - 1 / 1.5) / math.sqrt(1 - 1 / 1.5**2)
    assert refraction.axial_shift_eq11(0.003, math.pi / 2, 1.5) == pytest.approx(expect, rel=1e-12)


def test_refract_gives_the_whole_vector_and_grazes_at_the_critical_angle():
    """t = (sin theta_t, 0, cos theta_t) in the plane of incidence; at the critical angle
    (cos theta_i = 1/2, eta = sqrt(4/3): eta^2 sin^2 theta_i = 1 exactly in doubles) the ray leaves along
    the interface, t = (1, 0, 0); past it, and along the interface, refused."""
    v = np.array([[math.sin(0.4), 0.0, math.cos(0.4)], [-math.sin(0.2), 0.0, math.cos(0.2)]])
    t = refraction.refract(v, np.array([0.0, 0.0, 1.0]), 1 / 1.7)
    st = np.sin([0.4, -0.2]) / 1.7
    assert np.allclose(t, np.column_stack([st, [0, 0], np.sqrt(1 - st**2)]), rtol=0, atol=1e-15)
    crit = np.array([[math.sqrt(3) / 2, 0.0, 0.5]])
    assert np.allclose(refraction.refract(crit, np.array([0.0, 0.0, 1.0]), math.sqrt(4 / 3)), [[1.0, 0.0, 0.0]], rtol=0, atol=1e-15)
    with pytest.raises(InvalidInputError, match="total internal reflection"):
        refraction.refract(crit, np.array([0.0, 0.0, 1.0]), 1.2)
    with pytest.raises(InvalidInputError, match="along the normal"):
        refraction.refract(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.array([0.0, 0.0, 1.0]), 0.5)


def test_trace_plate_displaces_every_ray_by_eq10_of_its_own_incidence():
    """Off-axis rays through the 45 deg plate: the entry on the front face, the exit on the
    back face, the inside direction along exit - entry, and the exit line parallel to the
    ray at the perpendicular distance d sin(th - thr) / cos(thr) of eq. 10 for that ray's
    own incidence th (Snell written out here). Directions and normal need not be unit."""
    d, n, c = 0.003, 1.5, np.array([0.0, 0.0, 0.04])
    v = np.array([[0.1, 0.05, 1.0], [-0.2, 0.1, 1.0], [0.0, -0.15, 1.0], [0.3, 0.0, 1.0]])
    entry, exit_, inside = refraction.trace_plate(3.0 * v, 2.0 * N45, d, n, c)
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    assert np.allclose(entry @ N45, c @ N45, rtol=0, atol=1e-15) and np.allclose(exit_ @ N45, c @ N45 + d, rtol=0, atol=1e-15)
    assert np.allclose(np.cross(entry, u), 0.0, atol=1e-15)
    seg = exit_ - entry
    assert np.allclose(np.cross(seg, inside), 0.0, atol=1e-16) and np.allclose(np.linalg.norm(inside, axis=1), 1.0, rtol=0, atol=1e-15)
    th = np.arccos(u @ N45)
    thr = np.arcsin(np.sin(th) / n)
    dist = np.linalg.norm(np.cross(exit_, u), axis=1)  # the exit line's distance from the ray through the origin
    assert np.allclose(dist, d * np.sin(th - thr) / np.cos(thr), rtol=1e-12, atol=0)
    e0, x0, i0 = refraction.trace_plate(v, N45, 0.0, n, c)
    assert np.array_equal(e0, x0)


def test_trace_plate_refuses_rays_along_or_away_from_the_plate_and_plates_through_the_origin():
    v = np.array([[0.0, 0.0, 1.0]])
    for bad in ([1.0, 0.0, 0.0], [0.1, 0.0, -1.0]):  # along the face (v . n = 0 exactly), away from it
        with pytest.raises(InvalidInputError, match="travel toward the plate"):
            refraction.trace_plate(np.array([[0.0, 0.0, 1.0], bad]), [0.0, 0.0, 1.0], 0.003, 1.5, (0, 0, 0.04))
    for front in ((0.0, 0.0, 0.0), (0.1, 0.0, -0.1), (0.0, 0.0, -0.04)):  # on or behind the origin
        with pytest.raises(InvalidInputError, match="in front of the origin"):
            refraction.trace_plate(v, N45, 0.003, 1.5, front)
    for axis in np.vstack([np.eye(3), -np.eye(3)]):  # the default front point is the origin itself, for any normal
        with pytest.raises(InvalidInputError, match="in front of the origin"):
            refraction.trace_plate(axis[None], axis, 0.003, 1.5)


def test_two_lines_are_enough_for_a_convergence_point():
    """Two crossing lines meet in one point; one line, or points and directions of unequal
    count, are refused."""
    p = np.array([[1.0, 0.0, 0.5], [0.0, 2.0, 0.5]])
    u = np.array([[2.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # both through (0, 0, 0.5)
    assert np.allclose(refraction.convergence_point(p, u), [0.0, 0.0, 0.5], rtol=0, atol=1e-15)
    for pp, uu in ((p[:1], u[:1]), (p, u[:1])):
        with pytest.raises(InvalidInputError, match="at least 2"):
            refraction.convergence_point(pp, uu)


@pytest.mark.parametrize("theta_i, n", [(0.3, 1.5), (1.2, 1.8), (1.45, 1.5), (-0.6, 1.33)])
def test_eq10_at_other_incidences_is_the_traced_offset(theta_i, n):
    """m of eq. 10 against the exact trace of a ray at incidence theta_i through a plate
    (normal turned by theta_i about Y from the ray): the exit line's distance from the
    entering ray; 1.2 rad with n = 1.8 and 1.45 rad have theta_i > 2 theta_r."""
    d = 0.004
    nrm = np.array([math.sin(theta_i), 0.0, math.cos(theta_i)])
    _, exit_, _ = refraction.trace_plate([[0.0, 0.0, 1.0]], nrm, d, n, 0.05 * nrm)
    offset = math.hypot(exit_[0, 0], exit_[0, 1])  # the exit ray is parallel to the axis
    assert refraction.lateral_displacement(d, theta_i, n) == pytest.approx(math.copysign(offset, theta_i), rel=1e-12)


@pytest.mark.parametrize("theta_i, n", [(math.pi / 2, 3.0), (math.pi / 2, 1.5), (1.2, 1.8), (0.3, 1.5), (-0.4, 1.5), (0.05, 2.0)])
def test_eq11_written_in_the_incidence_angle(theta_i, n):
    """With phi1 = 90 deg - theta_i, sin(phi1 + thr) = cos(theta_i - thr), cos(phi1 + thr) =
    sin(theta_i - thr) and tan(phi1) = 1 / tan(theta_i): l = d / cos(thr) (1 - cos(theta_i
    - thr) + sin(theta_i - thr) / tan(theta_i)), Snell written out here (at grazing
    incidence the last term is 0)."""
    d = 0.003
    thr = math.asin(math.sin(theta_i) / n)
    last = 0.0 if theta_i == math.pi / 2 else math.sin(theta_i - thr) / math.tan(theta_i)
    expect = d / math.cos(thr) * (1 - math.cos(theta_i - thr) + last)
    assert refraction.axial_shift_eq11(d, theta_i, n) == pytest.approx(expect, rel=1e-12, abs=1e-18)


def test_convergence_point_takes_any_number_of_lines_with_as_many_points():
    """300 lines through one point (more than CPython's cached small integers, so a count
    compared by identity would fail) give it back; 2 points for 3 directions are refused."""
    rng = np.random.default_rng(4)
    c = np.array([0.02, 0.01, 0.5])
    u = rng.normal(size=(300, 3))
    p = c + u * rng.uniform(-1, 1, size=(300, 1))
    assert np.allclose(refraction.convergence_point(p, u), c, rtol=0, atol=1e-12)
    with pytest.raises(InvalidInputError, match="as many points as directions"):
        refraction.convergence_point(p[:2], u[:3])


def test_nearly_parallel_lines_are_refused_past_a_condition_of_1e12():
    """Two lines at an angle e: A = sum (I - u u^T) has eigenvalues 2, 1 + cos e and 1 - cos e,
    so cond(A) = 2 / (1 - cos e) ~ 4 / e^2: 4e10 at e = 1e-5 (solved), 4e14 at e = 1e-7
    (refused)."""
    p = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for e, ok in ((1e-5, True), (1e-7, False)):
        u = np.array([[1.0, 0.0, 0.0], [math.cos(e), math.sin(e), 0.0]])
        if ok:
            refraction.convergence_point(p, u)
        else:
            with pytest.raises(InvalidInputError, match="parallel"):
                refraction.convergence_point(p, u)
