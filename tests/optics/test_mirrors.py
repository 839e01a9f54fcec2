"""Mirror sizes (eqs. 2-4) against ray-mirror intersections; eqs. 5-8."""

import math

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.optics import mirrors


def _hits(ob, a, phi):
    """Distances from B of the two edge rays' hits on a mirror through (0, ob) at angle phi
    to the axis (2-D, camera at the origin looking along +z), by line intersection."""
    direction = np.array([math.sin(phi), -math.cos(phi)])  # the mirror line, at phi to the axis
    out = []
    for sgn in (-1, 1):
        ray = np.array([sgn * math.sin(a), math.cos(a)])
        # solve t ray = (0, ob) + s direction
        A = np.column_stack([ray, -direction])
        t, s = np.linalg.solve(A, [0.0, ob])
        out.append(abs(s))
    return sorted(out, reverse=True)


@pytest.mark.parametrize("phi_deg", [30.0, 45.0, 60.0, 90.0])
@pytest.mark.parametrize("a_deg", [5.0, 11.12, 20.0])
def test_eq2_segments_match_ray_intersections(phi_deg, a_deg):
    ob, a, phi = 0.07, math.radians(a_deg), math.radians(phi_deg)
    ab, bc = mirrors.mirror_segments(ob, a, phi)
    far, near = _hits(ob, a, phi)
    assert ab == pytest.approx(far, rel=1e-12) and bc == pytest.approx(near, rel=1e-12)


def test_eq3_and_eq4_are_eq2_at_45_and_90_deg():
    ob, a = 0.09, math.radians(11.0)
    assert mirrors.mirror_length_45(ob, a) == pytest.approx(mirrors.mirror_length(ob, a, math.pi / 4), rel=1e-13)
    assert mirrors.mirror_length_45(ob, a) == pytest.approx(math.sqrt(2) * ob * math.tan(2 * a), rel=1e-13)
    assert mirrors.mirror_length_90(ob, a) == pytest.approx(mirrors.mirror_length(ob, a, math.pi / 2), rel=1e-13)
    assert mirrors.mirror_length_90(ob, a) == pytest.approx(2 * ob * math.tan(a), rel=1e-13)


def test_eq5_is_half_a_baseline_shorter_than_two_cameras():
    b, a = 0.1, math.atan(3.2 / 16.276)
    z = mirrors.min_common_view_distance(b, a)
    assert z == pytest.approx(0.05 / (3.2 / 16.276) - 0.05, rel=1e-12)  # 204.31 mm
    assert z == pytest.approx(0.2043125, abs=1e-7)
    assert mirrors.min_common_view_distance_two_cameras(b, a) - z == pytest.approx(b / 2, rel=1e-12)
    # the left virtual camera at (-b/2, -b/2) sees the axis point (0, z) exactly on its field edge
    assert (b / 2) / (z + b / 2) == pytest.approx(math.tan(a), rel=1e-12)


@pytest.mark.parametrize("oi", [0.0, 0.03, 0.2])
def test_eqs6_to_8_extra_distance_is_half_baseline(oi):
    assert mirrors.extra_distance_o1h(oi, 0.1, math.radians(12.0)) == pytest.approx(0.05, rel=1e-12)


def test_fields_of_view_mirrors_cannot_serve():
    with pytest.raises(InvalidInputError, match="cannot serve"):
        mirrors.mirror_length_45(0.05, math.radians(45.0))
    with pytest.raises(InvalidInputError, match="ob"):
        mirrors.mirror_length_45(-0.05, 0.1)


def test_the_default_mirror_angle_is_45_deg():
    ob, a = 0.07, math.radians(11.12)
    assert mirrors.mirror_segments(ob, a) == mirrors.mirror_segments(ob, a, math.pi / 4)
    assert mirrors.mirror_length(ob, a) == pytest.approx(math.sqrt(2) * ob * math.tan(2 * a), rel=1e-13)  # eq. 3


def test_each_equation_serves_every_field_below_its_mirror_angle_and_none_at_it():
    """Eq. 2 needs a < phi: eqs. 3 and 6-8 (45 deg mirrors) take a up to just below 45 deg,
    eqs. 4 and 5 (the limit of 90 deg) up to just below 90 deg, and refuse a = phi; eq. 2's
    phi lies in (0, 90 deg]. The values just below the limits are the closed forms; a field
    at or beyond the limit is refused."""
    ob, b, a45, a90 = 0.05, 0.1, math.pi / 4 - 1e-3, math.pi / 2 - 1e-3
    assert mirrors.mirror_length_45(ob, a45) == pytest.approx(math.sqrt(2) * ob * math.tan(2 * a45), rel=1e-12)
    assert mirrors.extra_distance_o1h(0.03, b, a45) == pytest.approx(b / 2, rel=1e-9)
    assert mirrors.mirror_length_90(ob, a90) == pytest.approx(2 * ob * math.tan(a90), rel=1e-12)
    assert mirrors.min_common_view_distance(b, a90) == pytest.approx(b / (2 * math.tan(a90)) - b / 2, rel=1e-12)
    assert mirrors.min_common_view_distance_two_cameras(b, a90) == pytest.approx(b / (2 * math.tan(a90)), rel=1e-12)
    assert mirrors.mirror_length(ob, 0.5 - 1e-3, 0.5) == pytest.approx(sum(_hits(ob, 0.5 - 1e-3, 0.5)), rel=1e-9)
    for call in (lambda: mirrors.mirror_length_45(ob, math.pi / 4), lambda: mirrors.extra_distance_o1h(0.03, b, math.pi / 4),
                 lambda: mirrors.mirror_length_90(ob, math.pi / 2), lambda: mirrors.min_common_view_distance(b, math.pi / 2),
                 lambda: mirrors.min_common_view_distance_two_cameras(b, math.pi / 2),
                 lambda: mirrors.mirror_length(ob, 0.5, 0.5), lambda: mirrors.mirror_length(ob, 0.6, 0.5),
                 lambda: mirrors.mirror_length_45(ob, 0.9), lambda: mirrors.mirror_length_90(ob, 1.6),
                 lambda: mirrors.min_common_view_distance(b, 2.0), lambda: mirrors.extra_distance_o1h(0.03, b, 1.0)):
        with pytest.raises(InvalidInputError, match="cannot serve"):
            call()
    for phi in (-0.3, 0.0, math.pi / 2 + 1e-9, 2.0):
        with pytest.raises(InvalidInputError, match="phi must lie"):
            mirrors.mirror_segments(ob, 1e-3, phi)
    assert mirrors.mirror_length(ob, 5e-10, 1e-9) > 0  # the smallest angle allowed


def test_lengths_and_angles_must_be_positive():
    for call, name in ((lambda: mirrors.mirror_segments(0.0, 0.1), "ob"), (lambda: mirrors.mirror_length_90(0.0, 0.1), "ob"),
                       (lambda: mirrors.mirror_length_45(0.05, 0.0), "half field"),
                       (lambda: mirrors.min_common_view_distance(0.0, 0.1), "baseline"),
                       (lambda: mirrors.min_common_view_distance_two_cameras(-0.1, 0.1), "baseline"),
                       (lambda: mirrors.extra_distance_o1h(-1e-3, 0.1, 0.1), "oi"),
                       (lambda: mirrors.extra_distance_o1h(0.0, 0.0, 0.1), "baseline")):
        with pytest.raises(InvalidInputError, match=name):
            call()
