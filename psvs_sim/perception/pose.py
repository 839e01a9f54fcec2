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

Numerics: a frame's pose is a few hundred flops on 3x3 blocks, so the cores are Numba
kernels (:mod:`psvs_sim.jit`) written as loops, one per computation, over the shared small
linear algebra of :mod:`psvs_sim.linalg` (eigen-decomposition, solve, Rodrigues, Kabsch);
the public functions check their input, flatten batches to (N, ...) C-contiguous float64
(one compiled specialisation each) and call them. ``identify_leds`` is one kernel call.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from psvs_sim.errors import InvalidInputError, ModelError
from psvs_sim.jit import kernel_input, njit
from psvs_sim.linalg import all_finite, argmin, copy_into, eigh3, exp_so3_into, inverse_into, kabsch_planar_into, solve_into, sorts_before
from psvs_sim.targets import LedTarget

#: chi^2 (3 dof) above which the measured triangle is not the target (p ~ 1e-4).
FIT_GATE_CHI2 = 21.0
#: chi^2 lead the best apex choice needs over the second (about a 4-sigma separation).
APEX_MARGIN_CHI2 = 16.0
#: Levenberg-Marquardt limits of :func:`fit_pose_weighted` (iterations, predicted chi^2 decrease)
ITERATIONS, TOL = 30, 1e-4


# ---------------------------------------------------------------------------------------
# Public API: input checks and batching around the kernels below.


def side_lengths(points: np.ndarray) -> np.ndarray:
    """(..., 3) side lengths opposite each vertex of (..., 3, 3) triangles."""
    p, lead = _batch(points, "points", (3, 3))
    return _unbatch(_sides(p), lead)


@functools.lru_cache(maxsize=16)
def model_points(target: LedTarget) -> np.ndarray:
    """The target's (3, 3) model LEDs, read-only (a frozen target: computed once); planar
    (z = 0 in the TOB frame), as the closed-form :func:`_kabsch` needs. Every kernel gets
    this array (read-only, C-contiguous float64), so each compiles once."""
    m = np.array(target.led_positions(), dtype=float)
    if m.shape != (3, 3) or (m[:, 2] != 0).any():
        raise ModelError(f"the target's LEDs must be 3 points at z = 0 in its frame, got {m.tolist()}")
    m.setflags(write=False)
    return m


def gate_chi2(points: np.ndarray, point_cov: np.ndarray, target: LedTarget, model_sigma_m: float) -> np.ndarray:
    """(...,) a cheap, deliberately loose side-length chi^2 (the best apex choice) to
    discard pairings that are far from the target's triangle before the exact test
    (:func:`gate_kernel`)."""
    p, cov, lead = _batches(points, point_cov)
    return _unbatch(gate_kernel(p, cov, side_models(target), float(model_sigma_m)), lead)


@functools.lru_cache(maxsize=16)
def side_models(target: LedTarget) -> np.ndarray:
    """(3, 3) the target's side lengths for apex = vertex a (row a: the base opposite a)."""
    leg = np.hypot(target.height_m, target.base_m / 2)
    models = np.where(np.eye(3) > 0, target.base_m, leg)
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


def identify_leds(
    points: np.ndarray,
    point_cov: np.ndarray,
    target: LedTarget,
    model_sigma_m: float,
    gate: float = FIT_GATE_CHI2,
    margin: float = APEX_MARGIN_CHI2,
) -> Identity:
    """Label three measured LED positions (any order) as apex, +y base, -y base (see module
    doc); ``points`` (3, 3), ``point_cov`` (3, 3, 3). The decision is :func:`identify_kernel`'s."""
    p = _single(points, "points", (3, 3))
    cov = _single(point_cov, "point_cov", (3, 3, 3))
    test = identification_test(model_sigma_m, gate, margin)
    return identity(identify_kernel(p, cov, model_points(target), test), test.gate)


class IdentificationTest(NamedTuple):
    """How :func:`identify_kernel` tests a labelling: the model's error (metres, 1 sigma per
    coordinate), the chi^2 ``gate`` and apex ``margin``, and the weighted fit's iteration cap
    and convergence tolerance (chi^2)."""

    model_sigma_m: float
    gate: float
    margin: float
    iterations: int
    tol: float


def identification_test(model_sigma_m: float, gate: float = FIT_GATE_CHI2,
                        margin: float = APEX_MARGIN_CHI2) -> IdentificationTest:
    """An :class:`IdentificationTest` of Python floats with this module's fit settings: one
    compiled signature of the kernels that take it."""
    return IdentificationTest(float(model_sigma_m), float(gate), float(margin), ITERATIONS, TOL)


class Decision(NamedTuple):
    """:func:`identify_kernel`'s result: the status (IDENTIFIED, NO_MATCH, AMBIGUOUS or
    NOT_FINITE), the LED order (3,) of the best apex choice, the chi^2 (3,) per apex choice,
    the pose T (4, 4) and its covariance (6, 6) (meaningful when IDENTIFIED), and the best and
    second apex choices."""

    status: int
    order: np.ndarray
    chi2: np.ndarray
    T: np.ndarray
    covariance: np.ndarray
    best: int
    second: int


def identity(decision: Decision, gate: float) -> Identity:
    """The :class:`Identity` of a :class:`Decision` (of :func:`identify_kernel`, or of a kernel
    of another module that calls it), identified under the chi^2 ``gate``."""
    status, order, chi2, T, covariance, best, second = decision
    if status == IDENTIFIED:
        return Identity(tuple(order.tolist()), chi2, T, covariance)
    if status == NO_MATCH:
        return Identity(None, chi2, reason=f"the triangle does not match the target (chi2 {chi2[best]:.1f} > {gate})")
    if status == AMBIGUOUS:
        return Identity(None, chi2, reason=f"apex ambiguous: chi2 {chi2[best]:.1f} vs {chi2[second]:.1f} for another apex")
    raise InvalidInputError("identify_leds: points and point_cov must be finite")


def chi2_lower_bound(points: np.ndarray, point_cov: np.ndarray, target: LedTarget, pose: bool = False):
    """(...,) a lower bound of the weighted-fit chi^2 of :func:`fit_pose_weighted`, closed form.

    ``C_k^-1 >= I / lambda_max(C_k)``, so chi^2 is at least the residual of the rigid fit
    with scalar weights ``w_k = 1 / lambda_max(C_k)``, whose minimum is the weighted
    Kabsch/Horn solution (:func:`_kabsch`). ``pose=True`` also returns that fit's
    ``T_cam_tob`` (..., 4, 4).
    """
    p, cov, lead = _batches(points, point_cov, finite=True)
    _, e = _whitening(cov.reshape(-1, 3, 3), 0.0)
    bound, T = _kabsch(p, np.ascontiguousarray(1.0 / e.reshape(-1, 3, 3)[..., -1]), model_points(target))
    return (_unbatch(bound, lead), _unbatch(T, lead)) if pose else _unbatch(bound, lead)


def fit_pose_weighted(points: np.ndarray, point_cov: np.ndarray, target: LedTarget, iterations: int = ITERATIONS,
                      tol: float = TOL, T0: np.ndarray | None = None, covariance: bool = False):
    """Maximum-likelihood rigid fit of the model LEDs to measured ones with per-point
    covariances (the kernel :func:`_fit`); batched over leading dimensions.

    Minimises chi^2 = sum_k (P_k - R m_k - t)^T C_k^-1 (P_k - R m_k - t) by
    Levenberg-Marquardt from the Kabsch fit; all elements of a batch iterate together
    until every one has converged.
    ``T0`` starts the search (default: the Kabsch fit).
    Returns (T_cam_tob, chi^2 at the optimum, 3 degrees of freedom), and with
    ``covariance=True`` also the 6x6 covariance of :func:`fit_covariance` (from the normal
    matrix of the last iteration when that was evaluated at the returned pose).
    """
    extra = () if T0 is None else (_float(T0, "T0", (4, 4), finite=True),)
    p, cov, lead = _batches(points, point_cov, *extra, finite=True)
    m = model_points(target)
    F, _ = _whitening(cov.reshape(-1, 3, 3), 0.0)
    if T0 is None:
        T0 = _kabsch(p, np.ones((len(p), 3)), m)[1]
    else:
        T0 = _flat(extra[0], lead, (4, 4))
    cov6 = np.empty((len(p) if covariance else 0, 6, 6))
    T, chi2 = _fit(p, F.reshape(-1, 3, 3, 3), m, int(iterations), float(tol), T0, cov6)
    out = _unbatch(T, lead), _unbatch(chi2, lead)
    return out + (_unbatch(cov6, lead),) if covariance else out


def fit_covariance(T_cam_tob: np.ndarray, point_cov: np.ndarray, target: LedTarget) -> np.ndarray:
    """6x6 first-order covariance (J^T C^-1 J)^-1 of :func:`fit_pose_weighted` at its
    optimum, for LED covariances ``point_cov`` (3, 3, 3) in LED order; batched like it."""
    T = _float(T_cam_tob, "T_cam_tob", (4, 4), finite=True)
    cov = _float(point_cov, "point_cov", (3, 3, 3), finite=True)
    lead = np.broadcast_shapes(T.shape[:-2], cov.shape[:-3])
    F, _ = _whitening(_flat(cov, lead, (3, 3, 3)).reshape(-1, 3, 3), 0.0)
    T = _flat(T, lead, (4, 4))
    cov6 = np.empty((len(T), 6, 6))
    _covariances(T, F.reshape(-1, 3, 3, 3), model_points(target), cov6)
    return _unbatch(cov6, lead)


def fit_pose(points: np.ndarray, target: LedTarget) -> np.ndarray:
    """``T_cam_tob`` (4x4) fitting the model LEDs to measured ones in LED order (the
    unweighted Kabsch/Horn fit); (..., 3, 3) batches allowed."""
    p, lead = _batch(points, "points", (3, 3), finite=True)
    return _unbatch(_kabsch(p, np.ones((len(p), 3)), model_points(target))[1], lead)


def _float(x, name: str, tail: tuple[int, ...], finite: bool = False) -> np.ndarray:
    """``x`` as float64 with trailing shape ``tail`` (and finite), else a clear error."""
    a = np.asarray(x, dtype=np.float64)
    if a.shape[-len(tail):] != tail:
        raise InvalidInputError(f"{name} must have shape (..., {', '.join(map(str, tail))}), got {np.shape(x)}")
    if finite and not np.isfinite(a).all():
        raise InvalidInputError(f"{name} has a non-finite entry (NaN or inf)")
    return a


def _flat(a: np.ndarray, lead: tuple[int, ...], tail: tuple[int, ...]) -> np.ndarray:
    """``a`` broadcast to ``lead + tail`` as the (N, *tail) :func:`kernel_input` the kernels take."""
    if a.shape != lead + tail:
        a = np.broadcast_to(a, lead + tail)
    return kernel_input(a).reshape((-1,) + tail)


def _batch(x, name, tail, finite=False):
    """(``x`` as (N, *tail), its leading shape)."""
    a = _float(x, name, tail, finite)
    lead = a.shape[:a.ndim - len(tail)]
    return _flat(a, lead, tail), lead


def _batches(points, point_cov, *others, finite=False):
    """Triangles (N, 3, 3) and their covariances (N, 3, 3, 3), leading shapes broadcast
    (with those of ``others``, (..., 4, 4) start poses)."""
    p = _float(points, "points", (3, 3), finite)
    cov = _float(point_cov, "point_cov", (3, 3, 3), finite)
    lead = p.shape[:-2]
    if cov.shape[:-3] != lead or others:
        lead = np.broadcast_shapes(lead, cov.shape[:-3], *(o.shape[:-2] for o in others))
    return _flat(p, lead, (3, 3)), _flat(cov, lead, (3, 3, 3)), lead


def _unbatch(a: np.ndarray, lead: tuple[int, ...]):
    """A kernel's (N, ...) result with the caller's leading shape (a NumPy scalar for
    one unbatched value, as the array code gave)."""
    return a.reshape(lead + a.shape[1:])[()]


def _single(x, name, shape):
    """``x`` as the :func:`kernel_input` of exactly ``shape`` the kernels take."""
    a = kernel_input(x)
    if a.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got {a.shape}")
    return a


# ---------------------------------------------------------------------------------------
# Kernels. Loops over 3-vectors and 3x3 / 6x6 blocks; every argument a C-contiguous float64
# array (the model LEDs read-only) or a plain scalar. Non-finite values propagate as NaN
# (comparisons written so that NaN takes the branch NumPy's code took); nothing raises.

IDENTIFIED, NO_MATCH, AMBIGUOUS, NOT_FINITE = 0, 1, 2, 3

#: LED orders (rows: apex = vertex 0, 1, 2) by the sign of (P1 - P0) x (P2 - P0) . c, see
#: :func:`_orders`: index 0 for a negative sign, 1 for zero, 2 for positive.
_ORDERS = np.array([
    [[0, 2, 1], [1, 0, 2], [2, 1, 0]],
    [[0, 1, 2], [1, 0, 2], [2, 0, 1]],
    [[0, 1, 2], [1, 2, 0], [2, 0, 1]],
], dtype=np.int64)


@njit
def _orders(p):
    """(3, 3) LED orders of one measured triangle ``p`` (3, 3) for apex = vertex 0, 1, 2,
    the base LEDs ordered by the normal rule.

    The LEDs face the camera, so +z (= the normal with the right order) points away from
    it: with apex a and base LEDs (i, j), (P_i - P_a) x (P_j - P_a) . c must be positive
    (c the centroid), else i and j swap. For apex 1 that triple product is minus the one
    of apex 0 (the same vertices in the opposite cyclic order), for apex 2 the same, so
    one sign decides all three labellings.
    """
    ux, uy, uz = p[1, 0] - p[0, 0], p[1, 1] - p[0, 1], p[1, 2] - p[0, 2]
    vx, vy, vz = p[2, 0] - p[0, 0], p[2, 1] - p[0, 1], p[2, 2] - p[0, 2]
    s = ((uy * vz - uz * vy) * (p[0, 0] + p[1, 0] + p[2, 0]) + (uz * vx - ux * vz) * (p[0, 1] + p[1, 1] + p[2, 1])
         + (ux * vy - uy * vx) * (p[0, 2] + p[1, 2] + p[2, 2]))
    return _ORDERS[int(s > 0) - int(s < 0) + 1].copy()


@njit
def _sides(p):
    """(N, 3) side lengths of (N, 3, 3) triangles: side a = |P_(a+1) - P_(a+2)|."""
    out = np.empty((p.shape[0], 3))
    for n in range(p.shape[0]):
        for a in range(3):
            i, j = (a + 1) % 3, (a + 2) % 3
            s = 0.0
            for c in range(3):
                d = p[n, i, c] - p[n, j, c]
                s += d * d
            out[n, a] = math.sqrt(s)
    return out


@njit
def gate_kernel(p, cov, side_models, model_sigma_m):
    """(N,) the gate chi^2 of :func:`gate_chi2`: min over the apex choice r of
    sum_a (s_a - model_ra)^2 / var_a for the side lengths s of (N, 3, 3) triangles.

    Every side gets the variance of its endpoints' full covariance traces (not just along
    the side): a side's direction is itself uncertain when the depth noise is large, and
    this bound never rejects a true triangle for that reason.
    """
    s = _sides(p)
    out = np.empty(p.shape[0])
    var = np.empty(3)
    model_var = model_sigma_m * model_sigma_m
    for n in range(p.shape[0]):
        tr0 = cov[n, 0, 0, 0] + cov[n, 0, 1, 1] + cov[n, 0, 2, 2]
        tr1 = cov[n, 1, 0, 0] + cov[n, 1, 1, 1] + cov[n, 1, 2, 2]
        tr2 = cov[n, 2, 0, 0] + cov[n, 2, 1, 1] + cov[n, 2, 2, 2]
        total = tr0 + tr1 + tr2
        var[0], var[1], var[2] = total - tr0 + model_var, total - tr1 + model_var, total - tr2 + model_var
        best = np.inf
        for r in range(3):
            c = 0.0
            for a in range(3):
                d = s[n, a] - side_models[r, a]
                c += d * d / var[a]
            if c < best or c != c:  # NaN wins, as in np.min
                best = c
                if c != c:
                    break
        out[n] = best
    return out


@njit
def _whiten_rows(e, V, added_variance, F):
    """F = diag(e + k)^-1/2 V^T (``k`` = ``added_variance``) from C = V diag(e) V^T: F^T F =
    (C + k I)^-1, so F r has unit covariance; C + k I has C's eigenvectors, so one
    decomposition serves several k (the test's and the pose's covariances)."""
    for i in range(3):
        s = math.sqrt(e[i] + added_variance)
        for j in range(3):
            F[i, j] = V[j, i] / s


@njit
def _whitening(cov, added_variance):
    """(F (N, 3, 3) of :func:`_whiten_rows`, eigenvalues (N, 3) ascending of C + k I) for
    covariances ``cov`` (N, 3, 3): one decomposition gives the whitening and the largest
    variance the chi^2 bound needs."""
    F = np.empty(cov.shape)
    e = np.empty((cov.shape[0], 3))
    V = np.empty((3, 3))
    for n in range(cov.shape[0]):
        eigh3(cov[n], e[n], V)
        _whiten_rows(e[n], V, added_variance, F[n])
        for i in range(3):
            e[n, i] += added_variance
    return F, e


@njit
def _kabsch(p, w, m):
    """(bound (N,), T (N, 4, 4)) of :func:`kabsch_planar_into` for (N, 3, 3) points, (N, 3) weights."""
    bound = np.empty(p.shape[0])
    T = np.empty((p.shape[0], 4, 4))
    for n in range(p.shape[0]):
        bound[n] = kabsch_planar_into(p[n], w[n], m, T[n])
    return bound, T


@njit
def _residuals(p, F, m, R, t, q, rw):
    """Whitened residuals rw (9,) = F_k (p_k - R m_k - t) of one fit, with q (3, 3) rows
    R m_k; returns chi^2 = |rw|^2."""
    chi2 = 0.0
    for k in range(3):
        for i in range(3):
            q[k, i] = R[i, 0] * m[k, 0] + R[i, 1] * m[k, 1] + R[i, 2] * m[k, 2]
        r0, r1, r2 = p[k, 0] - q[k, 0] - t[0], p[k, 1] - q[k, 1] - t[1], p[k, 2] - q[k, 2] - t[2]
        for i in range(3):
            x = F[k, i, 0] * r0 + F[k, i, 1] * r1 + F[k, i, 2] * r2
            rw[3 * k + i] = x
            chi2 += x * x
    return chi2


@njit
def _normal_equations(F, q, rw, H, g):
    """H = J^T J (6, 6) and g = J^T rw (6,) for the whitened Jacobian J (9, 6) of the
    residuals P_k - R m_k - t (``q`` rows R m_k) under the perturbation t += dt,
    R <- exp([dw]_x) R: rows [-F_k, F_k [R m_k]_x] (d(R m_k) = dw x R m_k)."""
    J = np.empty((9, 6))
    for k in range(3):
        qx, qy, qz = q[k, 0], q[k, 1], q[k, 2]
        for i in range(3):
            f0, f1, f2 = F[k, i, 0], F[k, i, 1], F[k, i, 2]
            row = 3 * k + i
            J[row, 0], J[row, 1], J[row, 2] = -f0, -f1, -f2
            J[row, 3] = f1 * qz - f2 * qy  # (F [q]_x)_i
            J[row, 4] = f2 * qx - f0 * qz
            J[row, 5] = f0 * qy - f1 * qx
    for a in range(6):
        ga = 0.0
        for r in range(9):
            ga += rw[r] * J[r, a]
        g[a] = ga
        for b in range(a, 6):
            s = 0.0
            for r in range(9):
                s += J[r, a] * J[r, b]
            H[a, b] = s
            H[b, a] = s


@njit
def _fit(p, F, m, iterations, tol, T0, cov):
    """Levenberg-Marquardt of :func:`fit_pose_weighted` for points ``p`` (N, 3, 3) with
    whitening matrices ``F`` (N, 3, 3, 3) (:func:`_whitening`) from starts ``T0`` (N, 4, 4):
    (T (N, 4, 4), chi^2 (N,)); the covariances are written into ``cov`` (N, 6, 6), or not
    wanted when it is (0, 6, 6) (an array, not a flag: one compiled specialisation).

    Depth errors of a PSVS are far larger than lateral ones, so weighting matters (a
    triangle deformed along the optical axis costs little, one deformed across it a lot),
    and it makes the problem ill-conditioned: plain Gauss-Newton overshoots on a wrong
    labelling, whose chi^2 the identity test needs as much as the right one's. Marquardt's
    damping scales H's diagonal by (1 + lambda), lambda per element from 1e-4, x0.1 after
    a step that lowers chi^2, x10 (step refused) otherwise. Stops when the predicted
    decrease of every chi^2 is below ``tol`` (plus 0.1 % of it): every element of a batch
    converges, and all iterate until the last has (stopping a losing labelling early on
    its predicted decrease was tried and is unsafe: the damped step underestimates what
    is left). The covariance is inv(H) of the last iteration when H was evaluated at the
    returned pose, else recomputed there (:func:`_covariances`).
    """
    N = p.shape[0]
    R, t = T0[:, :3, :3].copy(), T0[:, :3, 3].copy()
    q = np.empty((N, 3, 3))
    rw = np.empty((N, 9))
    chi2 = np.empty(N)
    lam = np.full(N, 1e-4)
    H = np.empty((N, 6, 6))
    g = np.empty((N, 6))
    delta = np.empty((N, 6))
    covariance = cov.shape[0] > 0
    A, x = np.empty((6, 6)), np.empty((6, 1))
    E, Rn, tn, qn, rn = np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty((3, 3)), np.empty(9)
    for n in range(N):
        chi2[n] = _residuals(p[n], F[n], m, R[n], t[n], q[n], rw[n])
    H_at_pose, have_inverse = False, False  # H (and cov = inv(H)) evaluated at the returned poses
    for it in range(iterations):
        for n in range(N):
            _normal_equations(F[n], q[n], rw[n], H[n], g[n])
        H_at_pose = True
        # -g.delta = g^T (H (1 + lam I))^-1 g is (twice) the decrease a quadratic model
        # predicts: converged when tiny (absolutely for a chi^2 the tests look at,
        # relatively for a hopeless labelling). The undamped g^T H^-1 g bounds it from
        # above, so when the covariance inv(H) is wanted anyway, it is tried first once a
        # step has been taken (the usual last iteration): below the threshold, converged.
        have_inverse = False
        if covariance and it > 0:
            done = True
            for n in range(N):
                inverse_into(H[n], cov[n])
                s = 0.0
                for j in range(6):
                    v = 0.0
                    for i in range(6):
                        v += g[n, i] * cov[n, i, j]
                    s += v * g[n, j]
                if not s < tol + 1e-3 * chi2[n]:
                    done = False
            have_inverse = True
            if done:
                break
        done = True
        for n in range(N):
            for i in range(6):
                for j in range(6):
                    A[i, j] = H[n, i, j] * (1.0 + lam[n]) if i == j else H[n, i, j]
                x[i, 0] = g[n, i]
            solve_into(A, x)
            s = 0.0
            for i in range(6):
                delta[n, i] = -x[i, 0]
                s += g[n, i] * delta[n, i]
            if not -s < tol + 1e-3 * chi2[n]:
                done = False
        if done:
            break
        H_at_pose, have_inverse = False, False
        for n in range(N):
            exp_so3_into(delta[n, 3:], E)
            for i in range(3):
                for j in range(3):
                    Rn[i, j] = E[i, 0] * R[n, 0, j] + E[i, 1] * R[n, 1, j] + E[i, 2] * R[n, 2, j]
                tn[i] = t[n, i] + delta[n, i]
            chin = _residuals(p[n], F[n], m, Rn, tn, qn, rn)
            if chin < chi2[n]:
                copy_into(Rn, R[n])
                copy_into(tn, t[n])
                copy_into(qn, q[n])
                copy_into(rn, rw[n])
                chi2[n] = chin
                lam[n] *= 0.1
            else:
                lam[n] *= 10.0
    T = np.zeros((N, 4, 4))
    for n in range(N):
        for i in range(3):
            for j in range(3):
                T[n, i, j] = R[n, i, j]
            T[n, i, 3] = t[n, i]
        T[n, 3, 3] = 1.0
    if covariance:
        if not H_at_pose:
            _covariances(T, F, m, cov)
        elif not have_inverse:
            for n in range(N):
                inverse_into(H[n], cov[n])
    return T, chi2


@njit
def _covariances(T, F, m, cov):
    """cov (N, 6, 6) <- first-order pose covariances (J^T C^-1 J)^-1 at poses ``T`` (N, 4, 4)
    for LEDs with whitening matrices ``F`` (N, 3, 3, 3) (the Jacobian of :func:`_normal_equations`)."""
    N = T.shape[0]
    q, H, g, zero = np.empty((3, 3)), np.empty((6, 6)), np.empty(6), np.zeros(9)
    for n in range(N):
        for k in range(3):
            for i in range(3):
                q[k, i] = T[n, i, 0] * m[k, 0] + T[n, i, 1] * m[k, 1] + T[n, i, 2] * m[k, 2]
        _normal_equations(F[n], q, zero, H, g)
        inverse_into(H, cov[n])


@njit
def identify_kernel(p, cov, m, test):
    """The :class:`Decision` of :func:`identify_leds` for measured points ``p`` (3, 3) with
    covariances ``cov`` (3, 3, 3), the model LEDs ``m`` (3, 3) and the :class:`IdentificationTest`
    ``test``.

    Each labelling's test chi^2 is its weighted-fit minimum under the pixel noise plus the
    model's error (each point's covariance + model_sigma^2 / 2 I); the pose and its
    covariance are the pixel noise's (the model term only widens the tests). One
    eigen-decomposition per point gives both whitenings and the weights of the bound.

    Shortcut, exact in its decision: the labelling with the smallest closed-form lower
    bound of chi^2 (:func:`chi2_lower_bound`) is fitted alone (the test's fit and the
    pose's fit of it in one batch, both started from the bound's fit, near their optima);
    when every other labelling's bound already exceeds that test fit's chi^2 by
    ``margin``, their weighted fits cannot change the outcome and are skipped (their chi^2
    entries are then those bounds). Otherwise all three labellings are fitted from their
    Kabsch fits: the best must pass ``gate`` and lead the second by ``margin``, and its
    pose is refitted under the pixel noise alone.
    """
    # one return at the end (each return of this tuple of arrays is code of its own)
    model_sigma_m, gate, margin, iterations, tol = test
    orders = _orders(p)
    status, best, second, chi2 = NOT_FINITE, 0, 0, np.full(3, np.nan)
    T_fits, cov_fits, fit = np.empty((1, 4, 4)), np.empty((1, 6, 6)), 0  # the pose: element fit
    if all_finite(p) and all_finite(cov):
        added = model_sigma_m * model_sigma_m / 2
        W = np.empty((2, 3, 3, 3))  # [test, pose] whitening per measured point
        w, e, V = np.empty(3), np.empty(3), np.empty((3, 3))
        for k in range(3):
            eigh3(cov[k], e, V)
            _whiten_rows(e, V, added, W[0, k])
            _whiten_rows(e, V, 0.0, W[1, k])
            w[k] = 1.0 / (e[2] + added)  # a measured point's weight, whatever its label
        P, F3 = _labelled(p, W, orders, np.arange(3), np.zeros(3, dtype=np.int64))
        wo = np.empty((3, 3))
        for a in range(3):
            for k in range(3):
                wo[a, k] = w[orders[a, k]]
        bound, T_bound = _kabsch(P, wo, m)
        first = argmin(bound)
        both = np.arange(2)  # the test's whitening, the pose's
        P2, F2 = _labelled(p, W, orders, np.full(2, first), both)
        cov2 = np.empty((2, 6, 6))
        T2, chi2_2 = _fit(P2, F2, m, iterations, tol, _rows(T_bound, np.full(2, first)), cov2)
        test = chi2_2[0]
        ok = test <= gate
        for k in range(3):
            if k != first and not bound[k] - test >= margin:
                ok = False
        if ok:
            chi2 = bound.copy()
            chi2[first] = test
            status, best, second, T_fits, cov_fits, fit = IDENTIFIED, first, first, T2, cov2, 1
        else:
            T3, chi2 = _fit(P, F3, m, iterations, tol, _kabsch(P, np.ones((3, 3)), m)[1], np.empty((0, 6, 6)))
            # best and runner-up as np.argsort ranks them (insertion sort: stable, NaN last)
            best, second, third = 0, 1, 2
            if sorts_before(chi2[second], chi2[best]):
                best, second = second, best
            if sorts_before(chi2[third], chi2[second]):
                second, third = third, second
                if sorts_before(chi2[second], chi2[best]):
                    best, second = second, best
            if chi2[best] > gate:
                status = NO_MATCH
            elif chi2[second] - chi2[best] < margin:
                status = AMBIGUOUS
            else:
                P1, F1 = _labelled(p, W, orders, np.full(1, best), both[1:])
                cov_fits = np.empty((1, 6, 6))
                T_fits, _ = _fit(P1, F1, m, iterations, tol, _rows(T3, np.full(1, best)), cov_fits)
                status = IDENTIFIED
    return Decision(status, orders[best], chi2, T_fits[fit], cov_fits[fit], best, second)


@njit
def _labelled(p, W, orders, labelling, whitening):
    """A batch of fits of one measured triangle ``p`` (3, 3): element n has the points in
    the order ``orders[labelling[n]]`` with their whitening matrices ``W[whitening[n]]``
    ((2, 3, 3, 3): [test, pose] per measured point): (points (N, 3, 3), F (N, 3, 3, 3))."""
    N = labelling.shape[0]
    P, F = np.empty((N, 3, 3)), np.empty((N, 3, 3, 3))
    for n in range(N):
        for k in range(3):
            src = orders[labelling[n], k]
            for i in range(3):
                P[n, k, i] = p[src, i]
                for j in range(3):
                    F[n, k, i, j] = W[whitening[n], src, i, j]
    return P, F


@njit
def _rows(T, index):
    """T[index] for poses T (M, 4, 4) (a loop: fancy indexing compiles far more code)."""
    out = np.empty((index.shape[0], 4, 4))
    for n in range(index.shape[0]):
        for i in range(4):
            for j in range(4):
                out[n, i, j] = T[index[n], i, j]
    return out
