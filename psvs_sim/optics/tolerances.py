"""Build tolerances of the PSVS: the mirrors as built, and the virtual cameras they make.

A plane mirror with unit normal n through the point c reflects x to
S x = x - 2 (n . x - n . c) n: the 4x4 matrix [[I - 2 n n^T, 2 (n . c) n], [0, 1]] (det -1).
Light from a scene point P reaches the real camera O after mirror (2) then the splitter's
front face (1) (the reflected, ``left`` view), or after mirror (4) then mirror (3) and the
plate (the transmitted, ``right`` view). Unfolded, the camera sees the image of P in the
mirror nearer to it of the image of P in the farther one:

    left:  P_unf = S1 S2 P,     right (before the plate):  q = S3 S4 P.

A = S_near S_far is a proper rigid motion: a translation by twice the distance between
the planes when they are parallel (the ideal PSVS: O1 = (-b/2, 0, -b/2)), otherwise a
rotation about the planes' line of intersection by twice the angle between them. The
virtual camera's pose in the camera frame is T_cam_view = A^-1 (a pinhole at O sees
A P, so the camera frame seen through the mirrors is A^-1 of itself): a mirror tilted by
t rotates its view by 2 t.

Each mirror is tilted about its centre (point B of Fig. 3, where the view's optical axis
meets it) by two angles, applied to its nominal normal: the first about the camera's Y
axis (perpendicular to the plane of the mirrors' figure: it turns the view in the X-Z
plane, i.e. toes it in or out), the second about the mirror's in-plane axis ``axis_u``
(it tips the view up or down); positive angles are right-handed about +Y and +axis_u.
A position error moves the mirror along its nominal normal. The splitter's tilt turns
both its reflecting front face (left view) and the plate the right view crosses.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.geometry import rotation_from_theta_u


def reflection(normal: np.ndarray, point: np.ndarray) -> np.ndarray:
    """4x4 reflection in the plane through ``point`` with unit ``normal``."""
    n = np.asarray(normal, float)
    S = np.eye(4)
    S[:3, :3] -= 2.0 * np.outer(n, n)
    S[:3, 3] = 2.0 * float(n @ np.asarray(point, float)) * n
    return S


def tilted_normal(normal: np.ndarray, axis_u: np.ndarray, tilt_rad) -> np.ndarray:
    """The unit ``normal`` turned by ``tilt_rad[0]`` about the camera's +Y axis after
    ``tilt_rad[1]`` about the mirror's in-plane axis ``axis_u``."""
    t_y, t_u = float(tilt_rad[0]), float(tilt_rad[1])
    if t_y == 0.0 and t_u == 0.0:
        return np.asarray(normal, float)
    R = rotation_from_theta_u(np.array([0.0, t_y, 0.0])) @ rotation_from_theta_u(np.asarray(axis_u, float) * t_u)
    n = R @ np.asarray(normal, float)
    return n / np.linalg.norm(n)


def mirror_plane(normal, axis_u, centre, tilt_rad, offset_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(unit normal, point) of a mirror as built: tilted about its ``centre``, then moved
    ``offset_m`` along its nominal normal."""
    n0 = np.asarray(normal, float)
    return tilted_normal(n0, axis_u, tilt_rad), np.asarray(centre, float) + float(offset_m) * n0


def unfolding(near_plane, far_plane) -> np.ndarray:
    """A = S_near S_far (4x4, proper rigid): the camera-frame image of a scene point seen
    through the far mirror, then the near one."""
    return reflection(*near_plane) @ reflection(*far_plane)
