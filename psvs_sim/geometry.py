"""Rotations, poses and the paper's state vector: pure NumPy, shared by every layer.

Conventions (see README, "Conventions"):

* Poses are 4x4 homogeneous matrices named ``T_a_b``: the pose of frame b in frame a,
  so that ``p_a = T_a_b @ p_b``.
* The paper's state vector ``(x, y, z, thx, thy, thz)`` is in mm and degrees, and its
  angles are fixed-axis roll-pitch-yaw: ``R = Rz(thz) @ Ry(thy) @ Rx(thx)``.
* theta-u (axis times angle) is the rotation vector used by PBVS (ViSP's ``vpThetaUVector``).
* Camera frames follow OpenCV (+Z forward, +X right, +Y down). MuJoCo cameras look along
  their own -Z with +Y up: ``R_MJCAM_CVCAM`` turns one into the other.
"""

from __future__ import annotations

import math

import numpy as np

from psvs_sim.validation import finite_array, finite_vector

#: Rotation of an OpenCV camera frame expressed in the MuJoCo camera frame at the same
#: centre (x kept, y and z flipped). Its own inverse.
R_MJCAM_CVCAM = np.diag([1.0, -1.0, -1.0])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_IDENTITY = np.eye(4)
_IDENTITY.flags.writeable = False


def make_pose(R=None, t=None) -> np.ndarray:
    """A 4x4 transform from a rotation (default identity) and a translation (default zero)."""
    T = _IDENTITY.copy()  # half the cost of np.eye(4), called several times a step
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def invert_pose(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform without a general matrix inverse."""
    Rt = T[:3, :3].T
    inv = np.empty((4, 4))
    inv[:3, :3] = Rt
    inv[:3, 3] = -(Rt @ T[:3, 3])
    inv[3] = (0.0, 0.0, 0.0, 1.0)
    return inv


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply ``T`` to an (N, 3) array (or a single 3-vector) of points."""
    points = np.asarray(points, dtype=float)
    return points @ T[:3, :3].T + T[:3, 3]


def rpy_to_matrix(thx: float, thy: float, thz: float) -> np.ndarray:
    """Fixed-axis roll-pitch-yaw in radians: ``Rz(thz) @ Ry(thy) @ Rx(thx)``."""
    return rot_z(thz) @ rot_y(thy) @ rot_x(thx)


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix`, with thy in [-pi/2, pi/2].

    At the gimbal lock (|thy| = pi/2) only thx -+ thz is defined; thz is then set to 0.
    """
    sy = -R[2, 0]
    thy = np.arcsin(np.clip(sy, -1.0, 1.0))
    if abs(sy) < 1.0 - 1e-12:
        thx = np.arctan2(R[2, 1], R[2, 2])
        thz = np.arctan2(R[1, 0], R[0, 0])
    else:
        thz = 0.0
        thx = np.arctan2(-R[1, 2], R[1, 1])
    return np.array([thx, thy, thz])


def state_to_pose(state_mm_deg) -> np.ndarray:
    """The paper's state vector (x, y, z mm; thx, thy, thz deg) as a 4x4 pose in metres."""
    s = finite_vector(state_mm_deg, "state vector (x, y, z mm, thx, thy, thz deg)", 6)
    return states_to_poses(s[None])[0]


def states_to_poses(states_mm_deg) -> np.ndarray:
    """:func:`state_to_pose` of each row of an (N, 6) array: (N, 4, 4) poses in metres."""
    s = finite_array(states_mm_deg, "state vectors (x, y, z mm, thx, thy, thz deg; N x 6)", (None, 6))
    # Rz(thz) @ Ry(thy) @ Rx(thx) multiplied out (rpy_to_matrix), for all rows at once.
    (cx, cy, cz), (sx, sy, sz) = np.cos(np.radians(s[:, 3:])).T, np.sin(np.radians(s[:, 3:])).T
    T = np.zeros((len(s), 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 0, 2] = cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx
    T[:, 1, 0], T[:, 1, 1], T[:, 1, 2] = sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2] = -sy, cy * sx, cy * cx
    T[:, :3, 3] = s[:, :3] / 1000.0
    T[:, 3, 3] = 1.0
    return T


def pose_to_state(T: np.ndarray) -> np.ndarray:
    """A 4x4 pose in metres as the paper's state vector (mm and degrees)."""
    T = finite_array(T, "pose", (4, 4))
    return np.concatenate([T[:3, 3] * 1000.0, np.degrees(matrix_to_rpy(T[:3, :3]))])


def skew(w) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def theta_u(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, angle in [0, pi]) of a rotation matrix (log map of SO(3))."""
    # Scalar arithmetic: this runs several times per control cycle on one 3x3 matrix.
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(R, dtype=float)[:3, :3].tolist()
    angle = math.acos(min(max((r00 + r11 + r22 - 1.0) / 2.0, -1.0), 1.0))
    wx, wy, wz = r21 - r12, r02 - r20, r10 - r01
    if angle < 1e-6:
        return np.array([0.5 * wx, 0.5 * wy, 0.5 * wz])  # first order: sin(t)/t -> 1
    if math.pi - angle > 1e-4:
        k = angle / (2.0 * math.sin(angle))
        return np.array([k * wx, k * wy, k * wz])
    # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
    B = (np.asarray(R, dtype=float)[:3, :3] + np.eye(3)) / 2.0
    i = int(np.argmax(np.diag(B)))
    axis = B[:, i] / np.sqrt(max(B[i, i], 1e-300))
    if axis @ np.array([wx, wy, wz]) < 0:
        axis = -axis
    return angle * axis / np.linalg.norm(axis)


def rotation_from_theta_u(tu) -> np.ndarray:
    """Rodrigues' formula: the exp map of SO(3), R = I + sin(a) K + (1 - cos a) (k k^T - I)."""
    x, y, z = np.asarray(tu, dtype=float).reshape(3).tolist()
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return np.array([[1.0, -z, y], [z, 1.0, -x], [-y, x, 1.0]])  # I + [tu]_x
    kx, ky, kz = x / angle, y / angle, z / angle
    s, c = math.sin(angle), 1.0 - math.cos(angle)
    return np.array([
        [1.0 + c * (kx * kx - 1.0), c * kx * ky - s * kz, c * kx * kz + s * ky],
        [c * kx * ky + s * kz, 1.0 + c * (ky * ky - 1.0), c * ky * kz - s * kx],
        [c * kx * kz - s * ky, c * ky * kz + s * kx, 1.0 + c * (kz * kz - 1.0)],
    ])


def rotation_angle(R: np.ndarray) -> float:
    """Angle in radians of a rotation matrix (the geodesic distance to identity)."""
    return float(np.linalg.norm(theta_u(R)))


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Position (m) and orientation (rad) distance between two poses."""
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), rotation_angle(T_a[:3, :3].T @ T_b[:3, :3])


def pose_errors(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pose_error` of each pair of two (N, 4, 4) stacks: (N,) m and (N,) rad."""
    pos = np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1)
    return pos, np.array([rotation_angle(a[:3, :3].T @ b[:3, :3]) for a, b in zip(A, B)])


def matrix_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), MuJoCo's order, with w >= 0."""
    m = R
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_wxyz_to_matrix(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
