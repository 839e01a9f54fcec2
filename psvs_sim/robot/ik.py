"""Inverse kinematics of a full 6-D pose: damped least squares (Levenberg-Marquardt) with
joint limits, bounded iterations and seeded random restarts (:func:`solve_ik`), or along a
path of poses, each solve warm-started from its neighbour's solution (:func:`solve_ik_path`).

The error is taken in the world frame: position ``p* - p`` and orientation ``theta_u(R* R^T)``,
against the world-aligned Jacobian [linear; angular]; near the solution this is the exact
linearisation, so convergence is quadratic and residuals reach ~1e-12. A step is a 6 x 6
solve, where NumPy's cost per call, not the arithmetic, would set the time: it is a
compiled kernel (:mod:`psvs_sim.jit`), and the Pinocchio pass is taken without input checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.jit import kernel_input, njit
from psvs_sim.linalg import gram, log_so3_into, solve_into
from psvs_sim.validation import int_in_range, pose_matrices, pose_matrix, positive


@dataclass(frozen=True)
class IKResult:
    success: bool
    q: np.ndarray  # the solution, or the best configuration found (always within the limits)
    position_error_m: float
    orientation_error_rad: float
    iterations: int  # total over all attempts
    message: str


@njit
def _residual(T, T_target):
    """``[p* - p; theta_u(R* R^T)]`` of a pose ``T`` and its target."""
    err = np.empty(6)
    for i in range(3):
        err[i] = T_target[i, 3] - T[i, 3]
    D = np.empty((3, 3))  # R* R^T
    for i in range(3):
        for j in range(3):
            D[i, j] = T_target[i, 0] * T[j, 0] + T_target[i, 1] * T[j, 1] + T_target[i, 2] * T[j, 2]
    log_so3_into(D, err[3:])
    return err


def solve_ik(kin, T_target, frame: str = "flange", q0=None, *, position_tol: float = 1e-9,
             orientation_tol: float = 1e-9, max_iterations: int = 150, restarts: int = 30,
             seed: int = 0, max_step_rad: float = 0.5) -> IKResult:
    """Joint angles that put ``frame`` at ``T_target`` (4x4, base frame, metres).

    Tries ``q0`` first (default: ``kin.home``, the model's ``home`` keyframe), then up to ``restarts``
    random configurations drawn uniformly within the limits from ``numpy`` generator ``seed``.
    Never raises for an unreachable pose: returns ``success=False`` with the best residual.
    """
    T_target = kernel_input(pose_matrix(T_target, "T_target"))
    fid = kin.frame_id(frame)
    position_tol, orientation_tol, max_iterations, max_step = _options(position_tol, orientation_tol, max_iterations,
                                                                     max_step_rad)
    restarts = int_in_range(restarts, "restarts", 0, 10_000)
    lim = kin.limits
    q0 = _start(kin, q0)
    rng = np.random.default_rng(seed)
    best = None
    total = 0
    for attempt in range(restarts + 1):
        start = q0 if attempt == 0 else rng.uniform(lim.lower, lim.upper)
        q, err, iters = _solve_from(kin, fid, T_target, start, max_iterations, max_step, position_tol, orientation_tol)
        total += iters
        if best is None or _cost(err) < _cost(best[1]):
            best = (q, err)
        if _converged(err, position_tol, orientation_tol):
            break
    q, err = best
    pos_err, rot_err = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
    ok = _converged(err, position_tol, orientation_tol)
    msg = "converged" if ok else (
        f"no solution within the joint limits after {restarts + 1} attempts: best residual "
        f"{pos_err:.3g} m, {rot_err:.3g} rad (pose out of reach or blocked by the limits)")
    return IKResult(ok, q, pos_err, rot_err, total, msg)


@dataclass(frozen=True)
class IKPath:
    """The solutions along a path of targets (:func:`solve_ik_path`), one row per target."""

    success: np.ndarray  # (N,) bool
    q: np.ndarray  # (N, n) the solutions, or the best configurations found (within the limits)
    position_error_m: np.ndarray  # (N,)
    orientation_error_rad: np.ndarray  # (N,)
    iterations: int  # total over the path


def solve_ik_path(kin, targets, frame: str = "flange", q0=None, *, position_tol: float = 1e-9,
                  orientation_tol: float = 1e-9, max_iterations: int = 150, max_step_rad: float = 0.5) -> IKPath:
    """:func:`solve_ik` of each of ``targets`` (N, 4, 4), the first from ``q0`` (default
    ``kin.home``), each later one from the solution (or best configuration) of the one before,
    without restarts: neighbours on a path are close, and a random restart would change the
    arm's configuration. A target without a solution is reported, not raised.
    """
    targets = kernel_input(pose_matrices(targets, "targets"))
    fid = kin.frame_id(frame)
    position_tol, orientation_tol, max_iterations, max_step = _options(position_tol, orientation_tol, max_iterations,
                                                                     max_step_rad)
    q = _start(kin, q0)
    n = len(targets)
    qs, errs = np.empty((n, kin.nq)), np.empty((n, 6))
    total = 0
    for i in range(n):
        q, errs[i], iters = _solve_from(kin, fid, targets[i], q, max_iterations, max_step, position_tol, orientation_tol)
        qs[i] = q
        total += iters
    pos, rot = np.linalg.norm(errs[:, :3], axis=1), np.linalg.norm(errs[:, 3:], axis=1)
    return IKPath((pos <= position_tol) & (rot <= orientation_tol), qs, pos, rot, total)


def _options(position_tol, orientation_tol, max_iterations, max_step_rad):
    return (positive(position_tol, "position_tol"), positive(orientation_tol, "orientation_tol"),
            int_in_range(max_iterations, "max_iterations", 1, 100_000), positive(max_step_rad, "max_step_rad"))


def _start(kin, q0) -> np.ndarray:
    """The first start configuration: ``q0`` checked to lie within the limits, or ``kin.home``."""
    lim = kin.limits
    if q0 is None:
        return kernel_input(kin.home)
    q0 = kin.check_q(q0)
    if not lim.contains(q0):
        bad = int(np.argmax(lim.margin(q0) < 0))
        raise InvalidInputError(f"q0[{bad}] = {q0[bad]:.6g} rad is outside the joint limits "
                                f"[{lim.lower[bad]:.6g}, {lim.upper[bad]:.6g}]")
    return kernel_input(q0)


def _cost(err: np.ndarray) -> float:
    return float(err @ err)


def _converged(err, position_tol, orientation_tol) -> bool:
    return (math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2]) <= position_tol
            and math.sqrt(err[3] * err[3] + err[4] * err[4] + err[5] * err[5]) <= orientation_tol)


@njit
def _step(J, err, lam, q, max_step, lower, upper):
    """The damped least-squares step ``dq = J^T (J J^T + lam I)^-1 err`` from ``q``, its norm
    capped at ``max_step``; returns ``q + dq`` clipped to the limits."""
    m, n = J.shape
    A = gram(J)
    for i in range(m):
        A[i, i] += lam
    y = np.empty((m, 1))
    for i in range(m):
        y[i, 0] = err[i]
    solve_into(A, y)
    dq = np.zeros(n)
    norm2 = 0.0
    for k in range(n):
        for i in range(m):
            dq[k] += J[i, k] * y[i, 0]
        norm2 += dq[k] * dq[k]
    scale = max_step / math.sqrt(norm2) if math.sqrt(norm2) > max_step else 1.0
    out = np.empty(n)
    for k in range(n):
        out[k] = min(max(q[k] + dq[k] * scale, lower[k]), upper[k])
    return out


def _solve_from(kin, frame_id, T_target, q, max_iterations, max_step, position_tol, orientation_tol):
    lower, upper = kin.limits.lower, kin.limits.upper
    T, J = kin.pose_and_jacobian_unchecked(q, frame_id)
    err = _residual(T, T_target)
    lam = 1e-3  # Levenberg-Marquardt damping, adapted on every step
    for it in range(1, max_iterations + 1):
        if _converged(err, position_tol, orientation_tol):
            return q, err, it - 1
        q_new = _step(J, err, lam, q, max_step, lower, upper)
        T_new, J_new = kin.pose_and_jacobian_unchecked(q_new, frame_id)
        err_new = _residual(T_new, T_target)
        if _cost(err_new) < _cost(err):
            q, T, J, err = q_new, T_new, J_new, err_new
            lam = max(lam * 0.3, 1e-12)
        else:
            lam = lam * 10.0
            if lam > 1e6:  # stuck (at a limit or a local minimum): let a restart try
                break
    return q, err, it
