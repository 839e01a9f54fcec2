"""The mirror algebra of psvs_sim.optics.tolerances on its own, against independent
statements: a reflection as x - 2 (n . x - n . c) n, tilts as SciPy rotations, and the
unfolding of two mirrors as the rigid motion geometry says (a translation by twice their
distance when parallel, a rotation by twice their angle about their line otherwise)."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim.optics import tolerances

RNG = np.random.default_rng(11)
N = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)
U = np.array([1.0, 0.0, -1.0]) / math.sqrt(2.0)  # in the plane of N, perpendicular to Y


def _apply(T, x):
    return (T[:3, :3] @ x.T).T + T[:3, 3]


def test_a_reflection_moves_each_point_twice_its_distance_along_the_normal():
    n = RNG.normal(size=3)
    n /= np.linalg.norm(n)
    c = RNG.normal(size=3)
    x = RNG.normal(size=(20, 3))
    S = tolerances.reflection(n, c)
    expect = x - 2.0 * ((x @ n) - n @ c)[:, None] * n
    assert np.allclose(_apply(S, x), expect, rtol=0, atol=1e-14)
    assert np.array_equal(S[3], [0.0, 0.0, 0.0, 1.0]) and np.linalg.det(S) == pytest.approx(-1.0, abs=1e-14)
    assert np.allclose(S @ S, np.eye(4), rtol=0, atol=1e-14)


@pytest.mark.parametrize("tilt", [(0.0, 0.0), (0.01, 0.0), (0.0, -0.02), (0.03, 0.02)])
def test_a_tilted_normal_is_the_scipy_rotation_about_y_after_the_one_about_axis_u(tilt):
    expect = (Rotation.from_rotvec([0.0, tilt[0], 0.0]) * Rotation.from_rotvec(U * tilt[1])).apply(N)
    got = tolerances.tilted_normal(N, U, tilt)
    assert np.allclose(got, expect, rtol=0, atol=1e-15) and np.linalg.norm(got) == pytest.approx(1.0, abs=1e-15)


def test_a_mirror_as_built_turns_about_its_centre_and_moves_along_its_nominal_normal():
    c = np.array([0.02, 0.0, 0.05])
    n, p = tolerances.mirror_plane(N, U, c, (0.01, 0.0), 2e-4)
    assert np.allclose(n, tolerances.tilted_normal(N, U, (0.01, 0.0)), rtol=0, atol=0)
    assert np.allclose(p, c + 2e-4 * N, rtol=0, atol=1e-18)
    n0, p0 = tolerances.mirror_plane(N, U, c, (0.0, 0.0), 0.0)
    assert np.array_equal(n0, N) and np.array_equal(p0, c)


def test_parallel_mirrors_unfold_to_a_translation_by_twice_their_distance():
    """Planes n . x = 0.05 (near) and n . x = 0.12 (far): A = S_near S_far translates by
    2 (0.05 - 0.12) n, toward the near side."""
    A = tolerances.unfolding((N, 0.05 * N), (N, 0.12 * N))
    assert np.allclose(A[:3, :3], np.eye(3), rtol=0, atol=1e-15)
    assert np.allclose(A[:3, 3], 2 * (0.05 - 0.12) * N, rtol=0, atol=1e-15)


def test_mirrors_at_an_angle_unfold_to_a_rotation_by_twice_it_about_their_line():
    """The far mirror turned by t about Y through a point of the near one: the product of the
    reflections S_near S_far turns by twice the angle from the far plane to the near one,
    here -t about Y, so by -2 t, and keeps every point of the planes' line of intersection."""
    t = 0.03
    n_far = Rotation.from_rotvec([0.0, t, 0.0]).apply(N)
    c = np.array([0.0, 0.0, 0.07])
    A = tolerances.unfolding((N, c), (n_far, c))
    expect = Rotation.from_rotvec([0.0, -2 * t, 0.0]).as_matrix()
    assert np.allclose(A[:3, :3], expect, rtol=0, atol=1e-15)
    line = c + np.outer([-0.1, 0.0, 0.3], [0.0, 1.0, 0.0])  # along Y through c: in both planes
    assert np.allclose(_apply(A, line), line, rtol=0, atol=1e-15)


def test_no_tilt_keeps_the_nominal_normal_bit_for_bit():
    """A mirror with no tilt is as drawn: its normal is the nominal one itself, not turned by
    the identity and normalised again (|(1, 0, 1)/sqrt2| is 1 - 1.1e-16 in doubles, so a
    renormalised copy differs in the last bit), so a built PSVS with only some mirrors off
    keeps the others exactly."""
    from psvs_sim.optics.config import N_RIGHT, N_SPLITTER

    for n0 in (N_SPLITTER, N_RIGHT):
        assert not np.array_equal(n0 / np.linalg.norm(n0), n0)  # what renormalising would change
        assert np.array_equal(tolerances.tilted_normal(n0, U, (0.0, 0.0)), n0)
        assert np.array_equal(tolerances.mirror_plane(n0, U, np.zeros(3), (0.0, 0.0), 0.0)[0], n0)
