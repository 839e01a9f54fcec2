"""The compiled pose kernels against independent truths: the 3x3 eigen-decomposition
against LAPACK's (numpy.linalg.eigh), the 6x6 solve against numpy.linalg, Rodrigues
against SciPy's rotation vectors, the weighted fit against SciPy's least-squares
minimiser and its covariance against a finite-difference Jacobian; batched calls equal
per-element ones; bad input is refused clearly and NaN never raises inside a kernel."""

import numba
import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, rpy_to_matrix, transform_points
from psvs_sim import linalg
from psvs_sim.perception import pose
from psvs_sim.targets import LedTarget

TARGET = LedTarget()
#: for what only compiled kernels promise (NumPy's error model without warnings, one signature)
compiled = pytest.mark.skipif(numba.config.DISABLE_JIT, reason="the kernels run as Python (NUMBA_DISABLE_JIT)")


def _covariances(rng, n, depth=(10, 1000)):
    """(n, 3, 3) anisotropic covariances: depth-like elongated, as a stereo sensor's."""
    Q = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
    s = rng.uniform(1e-4, 2e-3, (n, 3)) ** 2
    s[:, 2] *= rng.uniform(*depth, n)
    return np.einsum("nij,nj,nkj->nik", Q, s, Q)


def _scene(rng, sigma=2e-3):
    T = make_pose(rpy_to_matrix(*rng.uniform(-0.6, 0.6, 3)), rng.uniform(-0.1, 0.1, 3) + [0, 0, 0.7])
    return transform_points(T, TARGET.led_positions()) + rng.normal(0, sigma, (3, 3)), _covariances(rng, 3)


def _eigh(C):
    e, V = np.empty(3), np.empty((3, 3))
    linalg.eigh3(np.ascontiguousarray(C), e, V)
    return e, V


def test_jacobi_eigh_agrees_with_lapack():
    """Random elongated covariances (condition up to ~1e7), diagonal ones, and repeated
    eigenvalues (where only the subspace is defined): eigenvalues as LAPACK's, orthonormal
    vectors that rebuild C, and the same vectors up to sign when the eigenvalues are apart."""
    rng = np.random.default_rng(0)
    cases = list(_covariances(rng, 300, depth=(1, 1e4)))
    cases += [np.diag(rng.uniform(1e-8, 1e-4, 3)) for _ in range(20)]
    cases += [np.eye(3) * 2e-6, np.diag([1e-6, 1e-6, 4e-6]), np.zeros((3, 3))]
    for C in cases:
        e, V = _eigh(C)
        e_ref, V_ref = np.linalg.eigh(C)
        scale = max(e_ref[-1], 1e-300)
        assert np.all(np.diff(e) >= 0)
        assert np.abs(e - e_ref).max() <= 1e-14 * scale
        assert np.abs(V.T @ V - np.eye(3)).max() < 1e-14
        assert np.abs(V @ np.diag(e) @ V.T - C).max() <= 1e-15 * scale
        gaps = np.diff(e_ref) / scale
        if gaps.min() > 1e-3:
            assert np.abs(np.abs(V.T @ V_ref) - np.eye(3)).max() < 1e-10


def test_whitening_inverts_the_covariance():
    """F^T F = (C + k I)^-1 for the test's and the pose's whitening."""
    rng = np.random.default_rng(1)
    C = _covariances(rng, 50)
    for k in (0.0, 3e-8):
        F, e = pose._whitening(C, k)
        Ck = C + k * np.eye(3)
        ref = np.linalg.inv(Ck)
        assert np.abs(F.transpose(0, 2, 1) @ F - ref).max(axis=(1, 2)) == pytest.approx(0, abs=1e-12 * np.abs(ref).max())
        assert e[:, -1] == pytest.approx(np.linalg.eigvalsh(Ck)[:, -1], rel=1e-14)


def test_gaussian_elimination_matches_numpy_solve_and_inverse():
    """Ill-conditioned SPD 6x6 systems (condition up to 1e10, as the fit's normal matrices):
    the solution to the accuracy the conditioning allows, the inverse likewise."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        Q = np.linalg.qr(rng.normal(size=(6, 6)))[0]
        H = Q @ np.diag(10.0 ** rng.uniform(-5, 5, 6)) @ Q.T
        b = rng.normal(size=(6, 1))
        x = b.copy()
        linalg.solve_into(H.copy(), x)
        ref = np.linalg.solve(H, b)
        cond = np.linalg.cond(H)
        assert np.abs(x - ref).max() <= 1e-14 * cond * np.abs(ref).max()
        assert np.abs(H @ x - b).max() <= 1e-14 * np.abs(H).max() * np.abs(x).max()
        inv = np.empty((6, 6))
        linalg.inverse_into(H, inv)
        assert np.abs(inv - np.linalg.inv(H)).max() <= 1e-14 * cond * np.abs(inv).max()


@pytest.mark.parametrize("angle", [0.0, 1e-20, 1e-8, 1e-3, 0.4, 3.0])
def test_rodrigues_equals_scipy_rotation_vectors(angle):
    rng = np.random.default_rng(3)
    for _ in range(20):
        axis = rng.normal(size=3)
        w = axis / np.linalg.norm(axis) * angle
        E = np.empty((3, 3))
        linalg.exp_so3_into(w, E)
        assert np.abs(E - Rotation.from_rotvec(w).as_matrix()).max() < 2e-16 * 4


def _whitened_residual(P, C, T):
    L = np.linalg.cholesky(np.linalg.inv(C))  # L L^T = C^-1: L^T r has unit covariance
    r = P - TARGET.led_positions() @ T[:3, :3].T - T[:3, 3]
    return np.einsum("kji,kj->ki", L, r).ravel()


def test_weighted_fit_reaches_the_least_squares_minimum():
    """fit_pose_weighted against SciPy's least_squares on the same chi^2 (its own
    rotation-vector parameterisation and finite-difference Jacobian): the chi^2 near the
    documented stopping rule (the damped step's predicted decrease below tol + 0.1 % of
    chi^2; the damping makes that underestimate what is left, here by up to 2x), and the
    pose no further from the minimum than that chi^2 excess allows, d^T H d ~ delta chi^2."""
    rng = np.random.default_rng(4)
    for _ in range(30):
        P, C = _scene(rng)
        T, chi2, cov = pose.fit_pose_weighted(P, C, TARGET, covariance=True)

        def res(x):
            return _whitened_residual(P, C, make_pose(Rotation.from_rotvec(x[3:]).as_matrix(), x[:3]))

        x0 = np.r_[T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_rotvec()]
        opt = least_squares(res, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        chi2_min = float(opt.fun @ opt.fun)
        assert chi2_min <= chi2 * (1 + 1e-12)
        assert chi2 - chi2_min <= 3 * (pose.TOL + 1e-3 * chi2)
        T_min = make_pose(Rotation.from_rotvec(opt.x[3:]).as_matrix(), opt.x[:3])
        d = np.r_[T[:3, 3] - T_min[:3, 3], Rotation.from_matrix(T[:3, :3] @ T_min[:3, :3].T).as_rotvec()]
        assert d @ np.linalg.solve(cov, d) <= 1.5 * (chi2 - chi2_min) + 1e-9


def test_fit_covariance_equals_the_inverse_normal_matrix_of_a_numerical_jacobian():
    """(J^T J)^-1 with J by central differences of the whitened residuals under the
    documented perturbation (t += dt, R <- exp([dw]_x) R)."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        P, C = _scene(rng)
        T = pose.fit_pose_weighted(P, C, TARGET)[0]
        J = np.empty((9, 6))
        for j in range(6):
            h = 1e-7 if j < 3 else 1e-6
            d = np.zeros(6)
            d[j] = h
            Tp, Tm = T.copy(), T.copy()
            Tp[:3, 3] += d[:3]
            Tm[:3, 3] -= d[:3]
            Tp[:3, :3] = Rotation.from_rotvec(d[3:]).as_matrix() @ T[:3, :3]
            Tm[:3, :3] = Rotation.from_rotvec(-d[3:]).as_matrix() @ T[:3, :3]
            J[:, j] = (_whitened_residual(P, C, Tp) - _whitened_residual(P, C, Tm)) / (2 * h)
        ref = np.linalg.inv(J.T @ J)
        cov = pose.fit_covariance(T, C, TARGET)
        s = np.sqrt(np.diag(ref))
        assert np.abs((cov - ref) / np.outer(s, s)).max() < 1e-6


def test_side_lengths_and_side_models_by_hand():
    """A 3-4-5 triangle away from the origin (side a is opposite vertex a), and the default
    target's sides for each apex: the base (60 mm) opposite the apex, legs hypot(50, 30) mm."""
    P = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 4.0, 0.0]]) + [1.0, -2.0, 5.0]
    assert pose.side_lengths(P).tolist() == [5.0, 4.0, 3.0]
    assert pose.side_lengths(np.stack([P, P[[2, 0, 1]]])).tolist() == [[5.0, 4.0, 3.0], [3.0, 5.0, 4.0]]
    leg = np.hypot(0.05, 0.03)
    assert pose.side_models(TARGET).tolist() == [[0.06, leg, leg], [leg, 0.06, leg], [leg, leg, 0.06]]
    assert np.allclose(pose.side_lengths(TARGET.led_positions()), pose.side_models(TARGET)[0], rtol=1e-15, atol=0)


def test_led_orders_follow_the_normal_rule():
    """pose._orders: for each apex a (row a) the base LEDs (i, j) are ordered so that
    (P_i - P_a) x (P_j - P_a) . c > 0, c the centroid (+z away from the camera), for
    triangles anywhere around the camera, of any size and either way round; a triangle whose plane
    holds the camera (the triple product exactly 0) gets the fixed rows [[0, 1, 2], [1, 0,
    2], [2, 0, 1]]."""
    rng = np.random.default_rng(14)
    for n in range(300):  # small triangles far off, then triangles as large as their distance
        P = rng.normal(size=3) * [0.3, 0.3, 1.0] + rng.normal(0, 0.05, (3, 3)) if n < 200 else rng.normal(size=(3, 3))
        orders = pose._orders(np.ascontiguousarray(P))
        c = P.mean(axis=0)
        for a in range(3):
            assert orders[a, 0] == a and sorted(orders[a].tolist()) == [0, 1, 2]
            i, j = orders[a, 1], orders[a, 2]
            assert np.cross(P[i] - P[a], P[j] - P[a]) @ c > 0
    flat = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, 2.0]])  # in the plane y = 0, as the camera
    assert pose._orders(flat).tolist() == [[0, 1, 2], [1, 0, 2], [2, 0, 1]]


def test_a_fit_without_iterations_is_its_start_with_that_starts_chi2():
    """iterations=0: the pose returned is the start (T0, or by default the unweighted Kabsch
    fit), exactly, and chi^2 its whitened residual by a Cholesky factor of C^-1 (measured
    7.3e-13 relative, with and without JIT: the covariances are elongated up to 1000x;
    3x allowed); T0 broadcasts over a batch."""
    rng = np.random.default_rng(15)
    for _ in range(10):
        P, C = _scene(rng)
        T0 = make_pose(rpy_to_matrix(*rng.uniform(-0.5, 0.5, 3)), rng.uniform(-0.05, 0.05, 3) + [0, 0, 0.7])
        T, chi2 = pose.fit_pose_weighted(P, C, TARGET, iterations=0, T0=T0)
        assert np.array_equal(T, T0)
        r = _whitened_residual(P, C, T0)
        assert abs(chi2 - r @ r) <= 2.2e-12 * (r @ r)
        T, chi2 = pose.fit_pose_weighted(P, C, TARGET, iterations=0)
        assert np.array_equal(T, pose.fit_pose(P, TARGET))
        T1 = make_pose(t=[0.0, 0.0, 0.6])
        Tb, chi2b = pose.fit_pose_weighted(P, C, TARGET, iterations=0, T0=np.stack([T0, T1]))
        assert Tb.shape == (2, 4, 4) and np.array_equal(Tb[0], T0) and np.array_equal(Tb[1], T1)
        r1 = _whitened_residual(P, C, T1)
        assert abs(chi2b[1] - r1 @ r1) <= 2.2e-12 * (r1 @ r1)
        # one triangle, a batch of covariance sets: the batch is the covariances'
        Tc, chi2c = pose.fit_pose_weighted(P, np.stack([C, C * 4.0]), TARGET, iterations=0)
        assert Tc.shape == (2, 4, 4) and np.array_equal(Tc[0], Tc[1]) and chi2c[0] == pytest.approx(4.0 * chi2c[1], rel=1e-12)
        Tc, chi2c = pose.fit_pose_weighted(P, np.stack([C, C * 4.0]), TARGET, iterations=0, T0=T0)
        assert Tc.shape == (2, 4, 4) and np.array_equal(Tc[1], T0) and chi2c[0] == pytest.approx(4.0 * chi2c[1], rel=1e-12)


def test_the_fits_covariance_is_fit_covariance_at_the_returned_pose():
    """However the fit stops (on the undamped or the damped predicted decrease, at the
    iteration cap after a step taken or refused, or before any step), its covariance is
    (J^T J)^-1 at the pose it returns: exactly fit_covariance there (the same normal matrix
    of the same pose, inverted alike), never a matrix of an earlier iterate."""
    rng = np.random.default_rng(13)
    stops = set()
    for _ in range(20):
        P, C = _scene(rng)
        T_start = pose.fit_pose(P, TARGET)
        for iterations, tol in ((30, pose.TOL), (0, pose.TOL), (1, pose.TOL), (2, pose.TOL), (3, 1e-12), (30, 1e3)):
            T, chi2, cov = pose.fit_pose_weighted(P, C, TARGET, iterations=iterations, tol=tol, covariance=True)
            assert np.array_equal(cov, pose.fit_covariance(T, C, TARGET))
            assert np.array_equal(T, pose.fit_pose_weighted(P, C, TARGET, iterations=iterations, tol=tol)[0])
            stops.add(bool(np.array_equal(T, T_start)))
    assert stops == {True, False}  # fits that stopped at their start and fits that moved


def test_polar_factor_of_near_collinear_triangles_equals_the_svd_one():
    """The closed-form fallback of the weighted Kabsch (sigma_2 / sigma_1 below 1e-6):
    where the polar factor is still unique (sigma_2 > 0), it is U V^T of numpy's SVD."""
    rng = np.random.default_rng(6)
    for off in (1e-8, 1e-9, 1e-10):
        for _ in range(50):
            b0 = rng.normal(size=3)
            B = np.column_stack([b0, rng.uniform(-2, 2) * b0]) + rng.normal(0, off, (3, 2))
            S = B.T @ B
            sv = np.linalg.svd(B, compute_uv=False)
            assert sv[1] / sv[0] < 1e-6  # the fallback's regime
            T = np.zeros((4, 4))
            linalg.polar_factor_singular(np.ascontiguousarray(B), S[0, 0], S[0, 1], S[1, 1], T)
            U, _, Vt = np.linalg.svd(B, full_matrices=False)
            # the direction of sigma_2 u_2 is known to eps sigma_1 / sigma_2 (LAPACK's too)
            assert np.abs(T[:3, :2] - U @ Vt).max() < 1e-15 * sv[0] / sv[1] * 100
            assert np.abs(T[:3, :3] @ T[:3, :3].T - np.eye(3)).max() < 1e-14
            assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0, abs=1e-14)


def test_batched_calls_equal_per_element_calls():
    """Over leading dimensions (2, 3) the batched wrappers give exactly the per-element
    results (the kernels loop over the batch with no cross-talk), except the weighted fit,
    whose elements all iterate until the last converges: each element is its own fit
    continued, so its chi^2 is never above the single fit's."""
    rng = np.random.default_rng(7)
    scenes = [_scene(rng) for _ in range(6)]
    P = np.stack([s[0] for s in scenes]).reshape(2, 3, 3, 3)
    C = np.stack([s[1] for s in scenes]).reshape(2, 3, 3, 3, 3)
    T_fit = pose.fit_pose(P, TARGET)
    bound, T_bound = pose.chi2_lower_bound(P, C, TARGET, pose=True)
    gate = pose.gate_chi2(P, C, TARGET, 2.5e-4)
    sides = pose.side_lengths(P)
    cov = pose.fit_covariance(T_fit, C, TARGET)
    T_w, chi2_w, cov_w = pose.fit_pose_weighted(P, C, TARGET, covariance=True)
    assert T_fit.shape == (2, 3, 4, 4) and bound.shape == gate.shape == chi2_w.shape == (2, 3)
    assert sides.shape == (2, 3, 3) and cov.shape == cov_w.shape == (2, 3, 6, 6)
    same_as_single = 0
    for i, j in np.ndindex(2, 3):
        p, c = P[i, j], C[i, j]
        assert np.array_equal(T_fit[i, j], pose.fit_pose(p, TARGET))
        b1, Tb1 = pose.chi2_lower_bound(p, c, TARGET, pose=True)
        assert bound[i, j] == b1 and np.array_equal(T_bound[i, j], Tb1)
        assert gate[i, j] == pose.gate_chi2(p, c, TARGET, 2.5e-4)
        assert np.array_equal(sides[i, j], pose.side_lengths(p))
        assert np.array_equal(cov[i, j], pose.fit_covariance(T_fit[i, j], c, TARGET))
        T1, chi1, cov1 = pose.fit_pose_weighted(p, c, TARGET, covariance=True)
        assert chi2_w[i, j] <= chi1
        same_as_single += np.array_equal(T_w[i, j], T1) and np.array_equal(cov_w[i, j], cov1)
    assert same_as_single >= 1  # the slowest element's fit is the batch's
    # a batch of copies of one fit is that fit; one covariance set broadcasts over the batch
    T2, chi2_2 = pose.fit_pose_weighted(np.stack([P[0, 0]] * 4), C[0, 0], TARGET)
    T1, chi1 = pose.fit_pose_weighted(P[0, 0], C[0, 0], TARGET)
    assert np.array_equal(T2, np.stack([T1] * 4)) and np.array_equal(chi2_2, np.full(4, chi1))


def test_bad_input_is_refused_with_a_clear_error():
    rng = np.random.default_rng(8)
    P, C = _scene(rng)
    bad = P.copy()
    bad[1, 2] = np.nan
    with pytest.raises(InvalidInputError, match="finite"):
        pose.identify_leds(bad, C, TARGET, 2.5e-4)
    with pytest.raises(InvalidInputError, match="finite"):
        pose.identify_leds(P, C * np.inf, TARGET, 2.5e-4)
    with pytest.raises(InvalidInputError, match="point_cov must have shape"):
        pose.identify_leds(P, C[:2], TARGET, 2.5e-4)
    with pytest.raises(InvalidInputError, match="points must have shape"):
        pose.identify_leds(P[:, :2], C, TARGET, 2.5e-4)
    with pytest.raises(InvalidInputError, match="points has a non-finite"):
        pose.fit_pose_weighted(bad, C, TARGET)
    with pytest.raises(InvalidInputError, match="T0 must have shape"):
        pose.fit_pose_weighted(P, C, TARGET, T0=np.eye(3))
    with pytest.raises(InvalidInputError, match="points must have shape"):
        pose.side_lengths(np.zeros((3, 2)))
    T = pose.fit_pose(P, TARGET)
    T[0, 3] = np.inf
    with pytest.raises(InvalidInputError, match="T_cam_tob has a non-finite entry"):
        pose.fit_covariance(T, C, TARGET)
    with pytest.raises(InvalidInputError, match="point_cov has a non-finite entry"):
        pose.fit_covariance(pose.fit_pose(P, TARGET), C * np.nan, TARGET)


@compiled
def test_nan_never_raises_inside_a_kernel():
    """The kernels take whatever reaches them (the wrappers check first) and return NaN."""
    rng = np.random.default_rng(9)
    P, C = _scene(rng)
    m = pose.model_points(TARGET)
    nan3 = np.full((3, 3), np.nan)
    e, V = _eigh(nan3)
    assert np.isnan(e).all()
    assert pose.identify_kernel(nan3, C, m, pose.identification_test(2.5e-4)).status == pose.NOT_FINITE
    bound, T = pose._kabsch(P[None], np.full((1, 3), np.nan), m)
    assert np.isnan(bound).all() and np.isnan(T[0, :3]).all()
    F = np.full((1, 3, 3, 3), np.nan)
    cov = np.empty((1, 6, 6))
    T, chi2 = pose._fit(P[None], F, m, pose.ITERATIONS, pose.TOL, make_pose()[None], cov)
    assert np.isnan(chi2).all() and np.isnan(cov).all()
    assert np.isnan(pose.gate_kernel(nan3[None], C[None], pose.side_models(TARGET), 2.5e-4)).all()
    # a singular (zero) covariance: no exception, no pose covariance
    ident = pose.identify_leds(transform_points(make_pose(t=[0, 0, 0.5]), TARGET.led_positions()), np.zeros((3, 3, 3)), TARGET, 1e-4)
    assert ident.ok and np.isnan(ident.covariance).all()


@compiled
def test_each_kernel_is_compiled_once():
    """Every kernel the wrappers call gets one argument type signature (C-contiguous
    float64, read-only model, float scalars), however the public functions are called:
    integer thresholds, read-only, non-contiguous and batched inputs."""
    rng = np.random.default_rng(10)
    P, C = _scene(rng)
    Pr = P.copy()
    Pr.setflags(write=False)
    pose.identify_leds(np.asfortranarray(P), C, TARGET, 2.5e-4, 21, 16)
    pose.identify_leds(Pr, C.tolist(), TARGET, 1)
    pose.fit_pose_weighted(np.stack([P, P]), C, TARGET, iterations=np.int32(5), tol=1, covariance=1)
    pose.fit_pose_weighted(Pr, C, TARGET, T0=pose.fit_pose(Pr, TARGET))
    pose.chi2_lower_bound(P[:, ::-1], C, TARGET, pose=True)
    pose.gate_chi2(np.stack([P, Pr]), C, TARGET, 1)
    pose.side_lengths(Pr)
    pose.fit_covariance(make_pose(t=[0, 0, 0.5]), C, TARGET)
    kernels = {k: v for k, v in vars(pose).items() if isinstance(v, numba.core.registry.CPUDispatcher)}
    for name in ("_orders", "_sides", "gate_kernel", "_whitening", "_kabsch", "_fit", "_covariances", "identify_kernel"):
        assert len(kernels[name].signatures) == 1, (name, kernels[name].signatures)
