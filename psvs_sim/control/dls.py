"""From a camera twist to joint velocities: hand-eye transfer and damped least squares.

The camera is rigid on the flange (``T_flange_cam``, the hand-eye transform). A camera twist
``(v_c, w_c)`` in the camera frame is, in world-aligned axes at the camera origin,
``(R_wc v_c, R_wc w_c)``; the camera Jacobian follows from the flange's world-aligned
Jacobian ``J_f = [J_v; J_w]`` by moving the reference point to the camera origin:
``J_c = [J_v - [p_c - p_f]x J_w; J_w]``.

The solve itself works in the camera's own axes, where the twist is given: with the
flange's Jacobian in flange axes ``J_f^local`` (Pinocchio's ``LOCAL``), the camera-frame
Jacobian is the constant adjoint ``Ad(T_cam_flange) = [R, [p]x R; 0, R]`` times it (one
product per cycle, no pose needed). World-aligned and camera axes differ by the rotation
``diag(R_wc, R_wc)``, which leaves ``J J^T``'s determinant and the damped least-squares
solution unchanged: both give the same joint velocities (tested).

Joint velocities come from damped least squares ``qd = J^T (J J^T + mu^2 I)^-1 x`` with
Nakamura's manipulability-based damping: ``mu^2 = mu_max^2 (1 - w / w0)^2`` when the
manipulability ``w = sqrt(det(J J^T))`` drops below ``w0``, zero otherwise, so the
solution is exact away from singularities and stays bounded at them. The defaults
(``w0 = 0.3``, ``mu_max = 0.1``) damp the PUMA 761 already in the outstretched postures of
the paper's servo (manipulability 0.13-0.36 there, smallest singular value 0.08-0.25):
the visual loop closes around the damped direction, and the joints are not asked for
speeds their jerk limits cannot deliver in time.

Both the manipulability and the solution come from one Cholesky factorisation of
``J J^T`` (``w`` is the product of the factor's diagonal); a second one of
``J J^T + mu^2 I`` follows only when damping is needed. With ``mu_max = 0`` and a singular
``J`` there is no solution: the joint velocities are NaN, which the Ruckig limiter turns
into a brake (flagged), never into motion. The per-cycle path (camera-axes Jacobian, the
solve, the limit zone) is one compiled kernel (:mod:`psvs_sim.jit`): a 6 x 6 problem,
where NumPy's and LAPACK's cost per call would be most of the time.

Joint-limit avoidance: within ``limit_zone`` (rad) of a limit, a joint's velocity toward
that limit is scaled down linearly to zero at the limit (the Ruckig limiter then also brakes
it before the limit).
"""

from __future__ import annotations

import numpy as np

from psvs_sim.geometry import invert_pose, skew
from psvs_sim.jit import kernel_input, njit
from psvs_sim.linalg import cholesky, cholesky_solve, gram
from psvs_sim.validation import finite_vector


def camera_jacobian(T_world_flange: np.ndarray, J_flange: np.ndarray, T_flange_cam: np.ndarray):
    """The camera pose and its world-aligned 6 x n Jacobian from the flange's."""
    T_wc = T_world_flange @ T_flange_cam
    r = T_wc[:3, 3] - T_world_flange[:3, 3]
    J = J_flange.copy()
    J[:3] -= skew(r) @ J_flange[3:]
    return T_wc, J


def twist_adjoint(T_a_b: np.ndarray) -> np.ndarray:
    """The 6x6 matrix taking a twist ``(v, w)`` in frame ``b`` to frame ``a``:
    ``v_a = R v_b + p x (R w_b)``, ``w_a = R w_b`` with ``T_a_b = (R, p)``."""
    R, p = T_a_b[:3, :3], T_a_b[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = Ad[3:, 3:] = R
    Ad[:3, 3:] = skew(p) @ R
    return Ad


def manipulability(J: np.ndarray) -> float:
    """Yoshikawa's measure ``sqrt(det(J J^T))``."""
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


@njit
def _dls(J, x, w0, mu_max):
    m, n = J.shape
    A = gram(J)
    L, w = cholesky(A)  # w = sqrt(det(J J^T)), 0 when singular
    if w < w0:
        damping = mu_max * mu_max * (1.0 - w / w0) ** 2
        for i in range(m):
            A[i, i] += damping
        L, ok = cholesky(A)
        if ok == 0.0:
            return np.full(n, np.nan)  # mu_max = 0 and J singular: no solution
    y = cholesky_solve(L, x)
    qd = np.zeros(n)
    for k in range(n):
        for i in range(m):
            qd[k] += J[i, k] * y[i]
    return qd


@njit
def _limit_zone(q, qd, lower, upper, zone):
    out = np.empty(qd.size)
    for k in range(qd.size):
        room = upper[k] - q[k] if qd[k] > 0 else q[k] - lower[k]  # to the limit the joint moves toward
        out[k] = qd[k] * min(max(room / zone, 0.0), 1.0)
    return out


@njit
def _resolve(Ad, J_local, twist, q, lower, upper, zone, w0, mu_max):
    """The camera-axes Jacobian ``Ad J_local``, its damped solve and the limit zone."""
    m, n = Ad.shape[0], J_local.shape[1]
    J = np.zeros((m, n))
    for i in range(m):
        for k in range(Ad.shape[1]):
            a = Ad[i, k]
            for j in range(n):
                J[i, j] += a * J_local[k, j]
    return _limit_zone(q, _dls(J, twist, w0, mu_max), lower, upper, zone)


class CameraTwistResolver:
    """Camera twist -> joint velocities for one robot: kinematics, hand-eye, DLS, limit zone.

    ``kinematics`` provides ``frame_id(frame)``, ``pose_and_jacobian_unchecked(q,
    frame_id) -> (T_world_frame, J)`` with a world-aligned ``[v; w]`` Jacobian and
    ``local_jacobian_unchecked(q, frame_id)`` with the frame's own axes
    (psvs_sim.robot.Kinematics).
    """

    def __init__(self, kinematics, T_flange_cam, lower, upper, frame: str = "flange",
                 w0: float = 0.3, mu_max: float = 0.1, limit_zone: float = 0.1):
        self.kin = kinematics
        self.T_flange_cam = np.asarray(T_flange_cam, dtype=float)
        self.lower = kernel_input(lower)
        self.upper = kernel_input(upper)
        self.frame = frame
        self._frame_id = kinematics.frame_id(frame)
        self._Ad_cam_flange = twist_adjoint(invert_pose(self.T_flange_cam))
        self.w0, self.mu_max, self.zone = float(w0), float(mu_max), float(limit_zone)

    def _q(self, q) -> np.ndarray:
        return finite_vector(q, "q (joint angles, rad)", self.lower.size)

    def camera_pose_and_jacobian(self, q):
        """The camera pose and its world-aligned Jacobian at joint angles ``q``."""
        return self._camera_pose_and_jacobian(self._q(q))

    def _camera_pose_and_jacobian(self, q: np.ndarray):
        T_wf, J_f = self.kin.pose_and_jacobian_unchecked(q, self._frame_id)
        return camera_jacobian(T_wf, J_f, self.T_flange_cam)

    def joint_velocities(self, q, twist_cam) -> np.ndarray:
        """Joint velocities (rad/s) that move the camera with ``twist_cam`` (camera frame)."""
        return self.joint_velocities_unchecked(self._q(q), np.asarray(twist_cam, dtype=float))

    def joint_velocities_unchecked(self, q: np.ndarray, twist_cam: np.ndarray) -> np.ndarray:
        """:meth:`joint_velocities` for per-cycle callers whose ``q`` is a finite float array of
        the robot's length (the simulated joint state) and ``twist_cam`` a float (6,) array."""
        return _resolve(self._Ad_cam_flange, kernel_input(self.kin.local_jacobian_unchecked(q, self._frame_id)),
                        kernel_input(twist_cam), kernel_input(q), self.lower, self.upper, self.zone, self.w0, self.mu_max)
