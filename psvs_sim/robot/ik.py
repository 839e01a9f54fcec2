"""Inverse kinematics of a full 6-D pose: damped least squares (Levenberg-Marquardt) with
joint limits, bounded iterations and seeded random restarts.

The error is taken in the world frame: position ``p* - p`` and orientation ``theta_u(R* R^T)``,
against the world-aligned Jacobian [linear; angular]; near the solution this is the exact
linearisation, so convergence is quadratic and residuals reach ~1e-12.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import theta_u
from psvs_sim.validation import int_in_range, pose_matrix, positive


@dataclass(frozen=True)
class IKResult:
    success: bool
    q: np.ndarray  # the solution, or the best configuration found (always within the limits)
    position_error_m: float
    orientation_error_rad: float
    iterations: int  # total over all attempts
    message: str


def _residual(T: np.ndarray, T_target: np.ndarray) -> np.ndarray:
    return np.concatenate([T_target[:3, 3] - T[:3, 3], theta_u(T_target[:3, :3] @ T[:3, :3].T)])


def solve_ik(kin, T_target, frame: str = "flange", q0=None, *, position_tol: float = 1e-9,
             orientation_tol: float = 1e-9, max_iterations: int = 150, restarts: int = 30,
             seed: int = 0, max_step_rad: float = 0.5) -> IKResult:
    """Joint angles that put ``frame`` at ``T_target`` (4x4, base frame, metres).

    Tries ``q0`` first (default: ``kin.home``, the model's ``home`` keyframe), then up to ``restarts``
    random configurations drawn uniformly within the limits from ``numpy`` generator ``seed``.
    Never raises for an unreachable pose: returns ``success=False`` with the best residual.
    """
    T_target = pose_matrix(T_target, "T_target")
    kin.frame_id(frame)
    position_tol = positive(position_tol, "position_tol")
    orientation_tol = positive(orientation_tol, "orientation_tol")
    max_iterations = int_in_range(max_iterations, "max_iterations", 1, 100_000)
    restarts = int_in_range(restarts, "restarts", 0, 10_000)
    lim = kin.limits
    if q0 is None:
        q0 = kin.home
    else:
        q0 = kin.check_q(q0)
        if not lim.contains(q0):
            bad = int(np.argmax(lim.margin(q0) < 0))
            raise InvalidInputError(f"q0[{bad}] = {q0[bad]:.6g} rad is outside the joint limits "
                                    f"[{lim.lower[bad]:.6g}, {lim.upper[bad]:.6g}]")
    rng = np.random.default_rng(seed)
    best = None
    total = 0
    for attempt in range(restarts + 1):
        start = q0 if attempt == 0 else rng.uniform(lim.lower, lim.upper)
        q, err, iters = _solve_from(kin, T_target, frame, start, max_iterations, max_step_rad,
                                    position_tol, orientation_tol)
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


def _cost(err: np.ndarray) -> float:
    return float(err @ err)


def _converged(err, position_tol, orientation_tol) -> bool:
    return np.linalg.norm(err[:3]) <= position_tol and np.linalg.norm(err[3:]) <= orientation_tol


def _solve_from(kin, T_target, frame, q, max_iterations, max_step, position_tol, orientation_tol):
    lower, upper = kin.limits.lower, kin.limits.upper
    T, J = kin.frame_pose_and_jacobian(q, frame)
    err = _residual(T, T_target)
    lam = 1e-3  # Levenberg-Marquardt damping, adapted on every step
    for it in range(1, max_iterations + 1):
        if _converged(err, position_tol, orientation_tol):
            return q, err, it - 1
        A = J @ J.T + lam * np.eye(6)
        dq = J.T @ np.linalg.solve(A, err)
        n = np.linalg.norm(dq)
        if n > max_step:
            dq *= max_step / n
        q_new = np.clip(q + dq, lower, upper)
        T_new, J_new = kin.frame_pose_and_jacobian(q_new, frame)
        err_new = _residual(T_new, T_target)
        if _cost(err_new) < _cost(err):
            q, T, J, err = q_new, T_new, J_new, err_new
            lam = max(lam * 0.3, 1e-12)
        else:
            lam = lam * 10.0
            if lam > 1e6:  # stuck (at a limit or a local minimum): let a restart try
                break
    return q, err, it
