"""Each kernel of psvs_sim.linalg against its NumPy statement, the readable form of its maths
(the ill-conditioned and singular regimes are in tests/perception/test_pose_kernels.py and
test_identity_shortcut.py)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim import linalg


def _spd(rng, n, spread=3.0):
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    return Q @ np.diag(10.0 ** rng.uniform(-spread, spread, n)) @ Q.T


def eigh3_ref(C):
    return np.linalg.eigh(C)


def cholesky_ref(A):
    L = np.linalg.cholesky(A)
    return L, float(np.prod(np.diag(L)))  # the product of the diagonal is sqrt(det A)


def cholesky_solve_ref(L, x):
    return np.linalg.solve(L @ L.T, x)


def exp_so3_ref(w):
    a = np.linalg.norm(w)
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if a == 0:
        return np.eye(3)
    return np.eye(3) + np.sin(a) / a * W + (1 - np.cos(a)) / a**2 * W @ W


def kabsch_ref(p, w, m):
    """min over rotations R and translations t of sum_k w_k |p_k - R m_k - t|^2, by the SVD."""
    wn = w / w.sum()
    pb, mb = wn @ p, wn @ m
    B = ((p - pb) * w[:, None]).T @ (m - mb)
    U, _, Vt = np.linalg.svd(B)
    R = U @ np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    t = pb - R @ mb
    return float(np.sum(w * np.sum((p - m @ R.T - t) ** 2, axis=1))), R, t


def test_eigh3_is_numpys_eigh():
    rng = np.random.default_rng(0)
    for _ in range(200):
        C = _spd(rng, 3)
        e, V = np.empty(3), np.empty((3, 3))
        linalg.eigh3(C, e, V)
        e_ref, _ = eigh3_ref(C)
        assert np.allclose(e, e_ref, rtol=1e-12, atol=1e-15 * e_ref.max())
        assert np.allclose(V @ np.diag(e) @ V.T, C, rtol=0, atol=1e-13 * e_ref.max())
        assert np.allclose(V.T @ V, np.eye(3), atol=1e-14)


def test_gram_is_j_times_its_transpose():
    rng = np.random.default_rng(4)
    for m, n in ((6, 6), (6, 7), (3, 5)):
        J = rng.normal(size=(m, n))
        A = linalg.gram(J)
        np.testing.assert_allclose(A, J @ J.T, rtol=1e-13, atol=1e-14)
        assert np.array_equal(A, A.T)  # mirrored exactly


def test_cholesky_and_its_solve_are_numpys():
    rng = np.random.default_rng(1)
    for n in (2, 3, 6):
        A, x = _spd(rng, n, spread=2.0), rng.normal(size=n)
        L, det_root = linalg.cholesky(A)
        L_ref, det_ref = cholesky_ref(A)
        assert np.allclose(L, L_ref, rtol=1e-12, atol=1e-14 * np.abs(L_ref).max())
        assert det_root == pytest.approx(det_ref, rel=1e-12)
        assert np.allclose(linalg.cholesky_solve(L, x), cholesky_solve_ref(L_ref, x), rtol=1e-9)
    assert linalg.cholesky(np.diag([1.0, -1.0]))[1] == 0.0  # not positive definite


def test_solve_and_inverse_are_numpys():
    rng = np.random.default_rng(2)
    for n in (3, 6):
        A, X = _spd(rng, n), rng.normal(size=(n, 2))
        out = X.copy()
        linalg.solve_into(A.copy(), out)
        assert np.allclose(out, np.linalg.solve(A, X), rtol=1e-9)
        inv = np.empty((n, n))
        linalg.inverse_into(A, inv)
        assert np.allclose(inv, np.linalg.inv(A), rtol=1e-9, atol=1e-12 * np.abs(np.linalg.inv(A)).max())


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.3, 3.1])
def test_exp_so3_is_rodrigues(angle):
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    w = axis / np.linalg.norm(axis) * angle
    E = np.empty((3, 3))
    linalg.exp_so3_into(w, E)
    assert np.allclose(E, exp_so3_ref(w), atol=1e-15)
    assert np.allclose(E, Rotation.from_rotvec(w).as_matrix(), atol=1e-15)


@pytest.mark.parametrize("angle,tol", [(0.0, 0.0), (1e-9, 1e-22), (2e-6, 1e-21), (0.3, 2e-16), (3.1, 5e-13),
                                       (np.pi - 5e-5, 2e-4), (np.pi, 3e-8)])
def test_log_so3_is_theta_u_and_scipys_rotation_vector(angle, tol):
    """Bitwise geometry.theta_u, whose statement it is; against SciPy within the measured
    error of its branches (3 x): 7.7e-5 within 5e-5 rad of pi, where the axis comes from the
    symmetric part and the antisymmetric one, of order pi - angle, is left out."""
    from psvs_sim.geometry import theta_u

    rng = np.random.default_rng(6)
    for _ in range(20):
        axis = rng.normal(size=3)
        R = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
        w = np.empty(3)
        linalg.log_so3_into(R, w)
        assert np.array_equal(w, theta_u(R))
        ref = Rotation.from_matrix(R).as_rotvec()
        if angle == np.pi:  # w and -w are the same half turn
            ref = ref if ref @ w >= 0 else -ref
        assert np.max(np.abs(w - ref)) <= tol


def test_kabsch_planar_is_the_svd_fit():
    rng = np.random.default_rng(4)
    m = np.array([[0.04, 0.0, 0.0], [-0.02, 0.03, 0.0], [-0.02, -0.03, 0.0]])
    for _ in range(100):
        R = Rotation.random(random_state=rng).as_matrix()
        p = m @ R.T + rng.normal(0, 0.5, 3) + rng.normal(0, 1e-3, (3, 3))
        w = rng.uniform(0.1, 10.0, 3)
        T = np.empty((4, 4))
        bound = linalg.kabsch_planar_into(p, w, m, T)
        ref, R_ref, t_ref = kabsch_ref(p, w, m)
        assert bound == pytest.approx(ref, rel=1e-7, abs=1e-15)
        assert np.allclose(T[:3, :3], R_ref, atol=1e-9) and np.allclose(T[:3, 3], t_ref, atol=1e-9)
        assert np.allclose(T[3], [0, 0, 0, 1])


def test_the_numpy_one_liners():
    rng = np.random.default_rng(5)
    src, dst = rng.normal(size=(3, 4)), np.empty((3, 4))
    linalg.copy_into(src, dst)
    assert np.array_equal(dst, src)
    assert linalg.all_finite(src) and not linalg.all_finite(np.array([1.0, np.inf]))
    for x in (rng.normal(size=7), np.array([2.0, np.nan, 1.0]), np.array([3.0, 1.0, 1.0])):
        assert linalg.argmin(x) == np.argmin(x)
    for a, b in ((1.0, 2.0), (2.0, 1.0), (1.0, np.nan), (np.nan, 1.0), (1.0, 1.0)):
        # a strictly before b in NumPy's order (NaN last): a stable sort of [b, a] puts a first
        assert linalg.sorts_before(a, b) == (np.argsort([b, a], kind="stable")[0] == 1)
