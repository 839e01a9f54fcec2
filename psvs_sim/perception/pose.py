"""The TOB's pose from its three reconstructed LEDs, LED identity, and their uncertainty.

Frame definition (the same as :class:`psvs_sim.targets.LedTarget`): origin at the
centroid of the three LEDs, +x from the centroid toward the apex LED, +z the plate
normal pointing away from the lit face (away from the camera that sees the LEDs),
+y = z x x; LED order 0 = apex, 1 = base LED at +y, 2 = base LED at -y.

``T_cam_tob`` is the maximum-likelihood rigid fit of the target's model LEDs to the
measured ones under their 3-D covariances (:func:`fit_pose_weighted`, Levenberg-Marquardt
started from the unweighted Kabsch/Horn fit :func:`fit_pose`). For noise-free points it
is exactly the frame above. The weighting matters for a stereo sensor: depth errors are
ten to a hundred times the lateral ones, and an unweighted fit would let them tilt
the frame.

Identity. The apex is the vertex where the two equal sides meet. Each of the three
labellings is fitted; its chi^2 (3 degrees of freedom: 9 coordinates, 6 pose
parameters) says how well the measured triangle is the target under that labelling.
The best must fit (below ``gate``) and beat the runner-up by ``margin``; otherwise the
identity is ambiguous and no pose is returned. Once the apex is known, the +y/-y base
LEDs follow from the normal: with the right order, (P1 - P0) x (P2 - P0) points along
+z, away from the camera.

Covariances: rotation errors are the rotation vector of ``R_est R_true^T`` expressed in
the camera frame; the 6x6 pose covariance orders (tx, ty, tz [m], rx, ry, rz [rad]) and
is the first-order (J^T C^-1 J)^-1 of the weighted fit.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from psvs_sim.errors import ModelError
from psvs_sim.targets import LedTarget

#: chi^2 (3 dof) above which the measured triangle is not the target (p ~ 1e-4).
FIT_GATE_CHI2 = 21.0
#: chi^2 lead the best apex choice needs over the second (about a 4-sigma separation).
APEX_MARGIN_CHI2 = 16.0
#: Levenberg-Marquardt limits of :func:`fit_pose_weighted` (iterations, predicted chi^2 decrease)
ITERATIONS, TOL = 30, 1e-4


def side_lengths(points: np.ndarray) -> np.ndarray:
    """(..., 3) side lengths opposite each vertex of (..., 3, 3) triangles."""
    e = _SIDES @ np.asarray(points, dtype=float)  # side a: P_(a+1) - P_(a+2)
    return np.sqrt((e * e).sum(axis=-1))


@functools.lru_cache(maxsize=16)
def _model(target: LedTarget) -> np.ndarray:
    """The target's (3, 3) model LEDs, read-only (a frozen target: computed once); planar
    (z = 0 in the TOB frame), as the closed-form :func:`_weighted_kabsch` needs."""
    m = np.array(target.led_positions(), dtype=float)
    if m.shape != (3, 3) or (m[:, 2] != 0).any():
        raise ModelError(f"the target's LEDs must be 3 points at z = 0 in its frame, got {m.tolist()}")
    m.setflags(write=False)
    return m


_SIDES = np.array([[0.0, 1.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -1.0, 0.0]])
_EYE3 = np.eye(3)


def gate_chi2(points: np.ndarray, point_cov: np.ndarray, target: LedTarget, model_sigma_m: float) -> np.ndarray:
    """(...,) a cheap, deliberately loose side-length chi^2 (the best apex choice) to
    discard pairings that are far from the target's triangle before the exact test.

    Every side gets the variance of its endpoints' full covariance traces (not just along
    the side): a side's direction is itself uncertain when the depth noise is large, and
    this bound never rejects a true triangle for that reason.
    """
    s = side_lengths(points)
    cov = np.asarray(point_cov, dtype=float)
    tr = cov.reshape(cov.shape[:-2] + (9,))[..., ::4].sum(axis=-1)  # traces
    var = tr.sum(axis=-1, keepdims=True) - tr + model_sigma_m**2  # side a: its endpoints' traces
    return (((s[..., None, :] - _side_models(target)) ** 2) / var[..., None, :]).sum(axis=-1).min(axis=-1)


@functools.lru_cache(maxsize=16)
def _side_models(target: LedTarget) -> np.ndarray:
    """(3, 3) the target's side lengths for apex = vertex a (row a: the base opposite a)."""
    leg = np.hypot(target.height_m, target.base_m / 2)
    models = np.where(_EYE3 > 0, target.base_m, leg)
    models.setflags(write=False)
    return models


@dataclass(frozen=True)
class Identity:
    """Which measured point is which LED: ``order[k]`` = index of LED k among the inputs,
    with the weighted fit of that labelling (pose, chi^2, 6x6 covariance)."""

    order: tuple[int, int, int] | None
    chi2: np.ndarray  # (3,) weighted-fit chi^2 per apex choice (vertex 0, 1, 2 of the input)
    T_cam_tob: np.ndarray | None = None
    covariance: np.ndarray | None = None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.order is not None


#: LED orders (rows: apex = vertex 0, 1, 2) by the sign of (P1 - P0) x (P2 - P0) . c, see
#: :func:`_labellings`: index 0 for a negative sign, 1 for zero, 2 for positive.
_ORDERS = np.array([
    [[0, 2, 1], [1, 0, 2], [2, 1, 0]],
    [[0, 1, 2], [1, 0, 2], [2, 0, 1]],
    [[0, 1, 2], [1, 2, 0], [2, 0, 1]],
])


def _labellings(points: np.ndarray) -> np.ndarray:
    """(3, 3) LED orders of one measured triangle (3, 3) for apex = vertex 0, 1, 2, the
    base LEDs ordered by the normal rule.

    The LEDs face the camera, so +z (= the normal with the right order) points away from
    it: with apex a and base LEDs (i, j), (P_i - P_a) x (P_j - P_a) . c must be positive
    (c the centroid), else i and j swap. For apex 1 that triple product is minus the one
    of apex 0 (the same vertices in the opposite cyclic order), for apex 2 the same, so
    one sign decides all three labellings.
    """
    (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = np.asarray(points, dtype=float).tolist()
    ux, uy, uz, vx, vy, vz = x1 - x0, y1 - y0, z1 - z0, x2 - x0, y2 - y0, z2 - z0
    s = (uy * vz - uz * vy) * (x0 + x1 + x2) + (uz * vx - ux * vz) * (y0 + y1 + y2) + (ux * vy - uy * vx) * (z0 + z1 + z2)
    return _ORDERS[(s > 0) - (s < 0) + 1]


def identify_leds(
    points: np.ndarray,
    point_cov: np.ndarray,
    target: LedTarget,
    model_sigma_m: float,
    gate: float = FIT_GATE_CHI2,
    margin: float = APEX_MARGIN_CHI2,
) -> Identity:
    """Label three measured LED positions (any order) as apex, +y base, -y base (see module doc).

    Shortcut, exact in its decision: the labelling with the smallest closed-form lower bound
    of chi^2 (:func:`chi2_lower_bound`) is fitted alone (the test's fit and the pose's fit
    of it in one batch); when every other labelling's bound already exceeds that test fit's
    chi^2 by ``margin``, their weighted fits cannot change the outcome and are skipped
    (their ``chi2`` entries are then those bounds). Otherwise all three labellings are fitted.
    """
    p = np.asarray(points, dtype=float)
    point_cov = np.asarray(point_cov, dtype=float)
    orders = _labellings(p)
    P = p[orders]  # (3 apex choices, 3, 3)
    # [test, pose] covariances per measured point. The test allows for the model's error
    # too: each labelling's chi^2 is its minimum under the pixel noise plus the model term.
    # The pose and its covariance are the pixel noise's (the model term only widens the tests).
    F, e = _whitening(point_cov, np.array([[[model_sigma_m**2 / 2]], [[0.0]]]))
    w = 1.0 / e[0, :, -1]  # a measured point's weight, whatever its label
    bound, T_bound = _weighted_kabsch(P, w[orders], _model(target))
    first = int(np.argmin(bound))
    o = orders[first]
    # both fits of this labelling started from the bound's fit, near their optima
    T2, chi2_2, cov2 = _fit_whitened(P[(first, first),], F[:, o], target, ITERATIONS, TOL, T_bound[(first, first),], True)
    test = float(chi2_2[0])
    if test <= gate and all(lb - test >= margin for k, lb in enumerate(bound.tolist()) if k != first):
        chi2 = bound.copy()
        chi2[first] = test
        return Identity(tuple(o.tolist()), chi2, T2[1], cov2[1])
    T, chi2 = _fit_whitened(P, F[0][orders], target, ITERATIONS, TOL, fit_pose(P, target), False)
    ranked = np.argsort(chi2)
    best, second = int(ranked[0]), int(ranked[1])
    if chi2[best] > gate:
        return Identity(None, chi2, reason=f"the triangle does not match the target (chi2 {chi2[best]:.1f} > {gate})")
    if chi2[second] - chi2[best] < margin:
        return Identity(None, chi2, reason=f"apex ambiguous: chi2 {chi2[best]:.1f} vs {chi2[second]:.1f} for another apex")
    T_best, _, cov = _fit_whitened(P[best], F[1][orders[best]], target, ITERATIONS, TOL, T[best], True)
    return Identity(tuple(orders[best].tolist()), chi2, T_best, cov)


def chi2_lower_bound(points: np.ndarray, point_cov: np.ndarray, target: LedTarget, pose: bool = False):
    """(...,) a lower bound of the weighted-fit chi^2 of :func:`fit_pose_weighted`, closed form.

    ``C_k^-1 >= I / lambda_max(C_k)``, so chi^2 is at least the residual of the rigid fit
    with scalar weights ``w_k = 1 / lambda_max(C_k)``, whose minimum is the weighted
    Kabsch/Horn solution (centroids and rotation in closed form). ``pose=True`` also
    returns that fit's ``T_cam_tob`` (..., 4, 4).
    """
    w = 1.0 / np.linalg.eigvalsh(point_cov)[..., -1]
    bound, T = _weighted_kabsch(np.asarray(points, dtype=float), w, _model(target))
    return (bound, T) if pose else bound


def _weighted_kabsch(p: np.ndarray, w: np.ndarray, m: np.ndarray):
    """Minimum over rigid motions of sum_k w_k |p_k - R m_k - t|^2 and its T (..., 4, 4), for
    points ``p`` (..., 3, 3), weights ``w`` (..., 3) and PLANAR model points ``m`` (3, 3)
    (z = 0, as :class:`LedTarget`'s), in closed form.

    With centred points p'_k, m'_k (weighted centroids; t maps one onto the other) the
    model's z = 0 leaves only R's first two columns A (3x2, orthonormal) in play: A
    maximises tr(A^T B), B = sum_k w_k p'_k m'_k^T (3x2), so A is B's polar factor
    B (B^T B)^-1/2 and the maximum is B's nuclear norm sqrt(tr S + 2 sqrt(det S)),
    S = B^T B (the 2x2 square root (S + sqrt(det S) I) / that norm); R = [A, a_1 x a_2]
    is a rotation whatever B, so no reflection case. A (near-)collinear measured triangle
    has a singular S: its bound is still exact and finite, and its rotation comes from
    B's SVD (any polar factor is optimal there).
    """
    wn = (w / w.sum(axis=-1, keepdims=True))[..., None, :]  # (..., 1, 3)
    m2 = m[:, :2]
    p_bar, m_bar = wn @ p, wn @ m2  # weighted centroids (..., 1, 3), (..., 1, 2)
    pc, mc = p - p_bar, m2 - m_bar
    pw = pc * w[..., None]
    B = pw.swapaxes(-1, -2) @ mc  # (..., 3, 2)
    S = B.swapaxes(-1, -2) @ B
    c = _skew_batch(B[..., 0]) @ B[..., 1:]  # b_0 x b_1 (..., 3, 1)
    sq = np.sqrt((c * c).sum(axis=(-1, -2)))  # sqrt(det S) = sigma_1 sigma_2 = |b_0 x b_1|: no cancellation
    tr = S[..., 0, 0] + S[..., 1, 1]
    nuc = np.sqrt(tr + 2.0 * sq)  # sigma_1 + sigma_2
    bound = np.maximum((pw * pc).sum(axis=(-1, -2)) + (mc * mc * w[..., None]).sum(axis=(-1, -2)) - 2.0 * nuc, 0.0)
    # A = B (S + sq I)^-1 nuc = B adj(S + sq I) / (sq nuc), adj(S + sq I) = (tr + sq) I - S;
    # det of that 2x2 factor is 1 / sq, so a_0 x a_1 = (b_0 x b_1) / sq
    T = np.zeros(w.shape[:-1] + (4, 4))
    R = T[..., :3, :3]
    R[..., :2] = B @ ((tr + sq)[..., None, None] * _EYE2 - S) / np.maximum(sq * nuc, 1e-300)[..., None, None]
    R[..., 2:] = c / np.maximum(sq, 1e-300)[..., None, None]
    singular = ~(sq > 1e-6 * tr)  # sigma_2 / sigma_1 below ~1e-6
    if singular.any():
        U, _, Vt = np.linalg.svd(B[singular], full_matrices=False)
        A = U @ Vt
        R[singular] = np.concatenate([A, np.cross(A[..., 0], A[..., 1])[..., None]], axis=-1)
    T[..., :3, 3] = p_bar[..., 0, :] - (R[..., :2] @ m_bar[..., 0, :, None])[..., 0]  # model centroid onto the measured one
    T[..., 3, 3] = 1.0
    return bound, T


_EYE2 = np.eye(2)


def fit_pose_weighted(points: np.ndarray, point_cov: np.ndarray, target: LedTarget, iterations: int = ITERATIONS,
                      tol: float = TOL, T0: np.ndarray | None = None, covariance: bool = False):
    """Maximum-likelihood rigid fit of the model LEDs to measured ones with per-point
    covariances; batched over leading dimensions.

    Minimises chi^2 = sum_k (P_k - R m_k - t)^T C_k^-1 (P_k - R m_k - t) by
    Levenberg-Marquardt from the Kabsch fit. Depth errors of a PSVS are far larger than
    lateral ones, so weighting matters (a triangle deformed along the optical axis costs
    little, one deformed across it a lot), and it makes the problem ill-conditioned:
    plain Gauss-Newton overshoots on a wrong labelling, whose chi^2 the identity test
    needs as much as the right one's. Stops when the predicted decrease of every chi^2 is
    below ``tol`` (plus 0.1 % of it): every element of a batch converges (stopping a
    losing labelling early on its predicted decrease was tried and is unsafe: the
    damped step underestimates what is left).
    ``T0`` starts the search (default: the Kabsch fit).
    Returns (T_cam_tob, chi^2 at the optimum, 3 degrees of freedom), and with
    ``covariance=True`` also the 6x6 covariance of :func:`fit_covariance` (from the normal
    matrix of the last iteration when that was evaluated at the returned pose).
    """
    p = np.asarray(points, dtype=float)
    return _fit_whitened(p, _whitening(point_cov)[0], target, iterations, tol, fit_pose(p, target) if T0 is None else T0, covariance)


def _fit_whitened(p, Linv, target, iterations, tol, T0, covariance):
    """:func:`fit_pose_weighted` for points ``p`` with whitening matrices ``Linv``
    (:func:`_whitening`) and a start ``T0``."""
    R, t = T0[..., :3, :3], T0[..., :3, 3]
    m = _model(target)
    Jw = np.empty(p.shape[:-2] + (3, 3, 6))

    def residual(R, t):
        q = m @ R.swapaxes(-1, -2)  # rows R m_k
        return q, (Linv @ (p - q - t[..., None, :])[..., None]).reshape(p.shape[:-2] + (9,))

    q, rw = residual(R, t)
    chi2 = (rw**2).sum(axis=-1)
    lam = 1e-4  # damping: one number until the elements of a batch disagree
    H_inv = None
    for it in range(iterations):
        J = _whitened_jacobian(Linv, q, Jw)
        H = J.swapaxes(-1, -2) @ J
        g = (rw[..., None, :] @ J)[..., 0, :]
        # -g.delta = g^T (H (1 + lam I))^-1 g is (twice) the decrease a quadratic model
        # predicts: converged when tiny (absolutely for a chi^2 the tests look at,
        # relatively for a hopeless labelling). The undamped g^T H^-1 g bounds it from
        # above, so when the covariance inv(H) is wanted anyway, it is tried first once a
        # step has been taken (the usual last iteration): below the threshold, converged.
        threshold = tol + 1e-3 * chi2
        if covariance and it:
            H_inv = np.linalg.inv(H)
            if ((g[..., None, :] @ H_inv @ g[..., None])[..., 0, 0] < threshold).all():
                break  # H was evaluated at the pose returned
        delta = -np.linalg.solve(H * (1.0 + np.multiply.outer(lam, _EYE6)), g[..., None])[..., 0]
        if (-(g * delta).sum(axis=-1) < threshold).all():
            break
        H_inv = None
        Rn, tn = _exp_so3(delta[..., 3:]) @ R, t + delta[..., :3]
        qn, rn = residual(Rn, tn)
        chin = (rn**2).sum(axis=-1)
        better = chin < chi2
        if better.all():  # the usual case (and a single fit's): no per-element selection
            R, t, q, rw, chi2, lam = Rn, tn, qn, rn, chin, lam * 0.1
        elif better.any():
            R = np.where(better[..., None, None], Rn, R)
            t = np.where(better[..., None], tn, t)
            q = np.where(better[..., None, None], qn, q)
            rw = np.where(better[..., None], rn, rw)
            chi2 = np.where(better, chin, chi2)
            lam = np.where(better, lam * 0.1, lam * 10.0)
        else:
            lam = lam * 10.0
    else:
        H = None
    T = np.zeros(p.shape[:-2] + (4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, t, 1.0
    if not covariance:
        return T, chi2
    if H is None:
        return T, chi2, _covariance(T, Linv, target)
    return T, chi2, np.linalg.inv(H) if H_inv is None else H_inv


_EYE6 = np.eye(6)
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0
#: ([q]_x)_ab = -eps_abd q_d as one product: [q]_x = (q @ _SKEW).reshape(3, 3)
_SKEW = -_EPS.transpose(2, 0, 1).reshape(3, 9)


def _exp_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula, batched: exp([w]_x) = I + sin(a)/a W + 2 (sin(a/2) / a)^2 W^2.

    The half-angle form of (1 - cos a) / a^2 has no cancellation, so both coefficients are
    exact to rounding for any a > 0 however small; a = 0 (W = 0) only needs a finite
    stand-in for a.
    """
    a = np.maximum(np.sqrt((w * w).sum(axis=-1)), 1e-300)[..., None, None]
    W = _skew_batch(w)
    h = np.sin(0.5 * a) / a
    return _EYE3 + np.sin(a) / a * W + 2.0 * h * h * (W @ W)


def fit_covariance(T_cam_tob: np.ndarray, point_cov: np.ndarray, target: LedTarget) -> np.ndarray:
    """6x6 first-order covariance (J^T C^-1 J)^-1 of :func:`fit_pose_weighted` at its
    optimum, for LED covariances ``point_cov`` (3, 3, 3) in LED order; batched like it."""
    return _covariance(np.asarray(T_cam_tob, dtype=float), _whitening(point_cov)[0], target)


def _covariance(T, Linv, target):
    q = _model(target) @ T[..., :3, :3].swapaxes(-1, -2)  # rows R m_k
    Jw = _whitened_jacobian(Linv, q, np.empty(q.shape + (6,)))
    return np.linalg.inv(Jw.swapaxes(-1, -2) @ Jw)


def _whitening(point_cov: np.ndarray, added_variance=0.0) -> tuple[np.ndarray, np.ndarray]:
    """(F, eigenvalues of C ascending): F = diag(e)^-1/2 V^T from C = V diag(e) V^T, so that
    F^T F = C^-1 and F r has unit covariance (one decomposition gives the whitening and
    the largest variance the chi^2 bound needs). ``added_variance`` (a scalar, or an array
    that broadcasts against the eigenvalues and adds leading axes) whitens C + k I instead:
    it has C's eigenvectors, so one decomposition serves several k."""
    e, V = np.linalg.eigh(point_cov)
    e = e + added_variance
    return V.swapaxes(-1, -2) / np.sqrt(e)[..., None], e


def _whitened_jacobian(Linv, q, out):
    """Whitened Jacobian (..., 9, 6) of the residuals P_k - R m_k - t (``q`` (..., 3, 3) rows
    R m_k) for the perturbation t += dt, R <- exp([dw]) R: rows [-L^-1, L^-1 [R m_k]_x],
    written into ``out`` (..., 3, 3, 6)."""
    out[..., :3] = -Linv
    out[..., 3:] = Linv @ _skew_batch(q)
    return out.reshape(q.shape[:-2] + (9, 6))


def _skew_batch(q: np.ndarray) -> np.ndarray:
    """[q]_x for (..., 3) vectors: (..., 3, 3)."""
    return (q @ _SKEW).reshape(q.shape + (3,))


def fit_pose(points: np.ndarray, target: LedTarget) -> np.ndarray:
    """``T_cam_tob`` (4x4) fitting the model LEDs to measured ones in LED order (the
    unweighted Kabsch/Horn fit); (..., 3, 3) batches allowed."""
    p = np.asarray(points, dtype=float)
    return _weighted_kabsch(p, np.ones(p.shape[:-1]), _model(target))[1]
