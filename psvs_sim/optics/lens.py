"""The real camera's lens and sensor as built: OpenCV's distortion model (radial k1, k2,
k3 and tangential p1, p2) and its tilted-sensor model (tau_x, tau_y), the same functions
as ``cv2.projectPoints`` with the 14 coefficients (k1, k2, p1, p2, k3, 0, 0, 0, 0, 0, 0, 0,
tau_x, tau_y) (tested against it).

Both views pass through the one lens onto the one sensor, so the model acts on the camera
frame ray of either view, after the mirrors and the plate. With normalised coordinates
x = X/Z, y = Y/Z and r^2 = x^2 + y^2:

    x' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y' = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
    (x'', y'', 1) ~ M(tau) (x', y', 1),  u = fx x'' + cx,  v = fy y'' + cy

with M(tau) = [[R22, 0, -R02], [0, R22, -R12], [0, 0, 1]] R, R = Ry(tau_y) Rx(tau_x) (the
sensor plane turned by tau, seen through the lens's centre of projection: a homography).
"""

from __future__ import annotations

import math

import numpy as np

from psvs_sim.jit import njit

#: OpenCV's names of the distortion coefficients kept by ``PSVSConfig.lens_distortion``.
DISTORTION_NAMES = ("k1", "k2", "p1", "p2", "k3")


def tilt_matrix(tau_x: float, tau_y: float) -> np.ndarray:
    """OpenCV's 3x3 tilted-sensor homography M(tau) (see the module docstring)."""
    cx, sx, cy, sy = math.cos(tau_x), math.sin(tau_x), math.cos(tau_y), math.sin(tau_y)
    rot_x = np.array([[1.0, 0.0, 0.0], [0.0, cx, sx], [0.0, -sx, cx]])
    rot_y = np.array([[cy, 0.0, -sy], [0.0, 1.0, 0.0], [sy, 0.0, cy]])
    R = rot_y @ rot_x
    proj_z = np.array([[R[2, 2], 0.0, -R[0, 2]], [0.0, R[2, 2], -R[1, 2]], [0.0, 0.0, 1.0]])
    return proj_z @ R


def opencv_coefficients(distortion, sensor_tilt_rad) -> np.ndarray:
    """The 14 OpenCV distortion coefficients of the lens and the sensor tilt."""
    k1, k2, p1, p2, k3 = (float(c) for c in distortion)
    return np.array([k1, k2, p1, p2, k3, 0, 0, 0, 0, 0, 0, 0, float(sensor_tilt_rad[0]), float(sensor_tilt_rad[1])])


@njit
def lens_pixel(K, dist, M, dx, dy, dz, ahead, u_hi, v_hi):
    """Pixel (u, v) of the camera-frame ray (dx, dy, dz) through the lens ``dist``
    (k1, k2, p1, p2, k3), the sensor tilt ``M`` (3, 3) and the intrinsics K, and whether it
    lies on the sensor (as :func:`psvs_sim.optics.projection.ray_pixel`)."""
    if not ahead:
        return np.nan, np.nan, False
    x, y = dx / dz, dy / dz
    r2 = x * x + y * y
    radial = 1.0 + r2 * (dist[0] + r2 * (dist[1] + r2 * dist[4]))
    xd = x * radial + 2.0 * dist[2] * x * y + dist[3] * (r2 + 2.0 * x * x)
    yd = y * radial + dist[2] * (r2 + 2.0 * y * y) + 2.0 * dist[3] * x * y
    w = M[2, 0] * xd + M[2, 1] * yd + M[2, 2]
    xt = (M[0, 0] * xd + M[0, 1] * yd + M[0, 2]) / w
    yt = (M[1, 0] * xd + M[1, 1] * yd + M[1, 2]) / w
    u = K[0, 0] * xt + K[0, 1] * yt + K[0, 2]
    v = K[1, 1] * yt + K[1, 2]
    return u, v, u >= -0.5 and u <= u_hi and v >= -0.5 and v <= v_hi


def radial_fold(distortion, r_edge: float) -> float | None:
    """The normalised radius at or below ``r_edge`` where the radial map
    r_d = r (1 + k1 r^2 + k2 r^4 + k3 r^6) stops increasing (two rays would land on one
    pixel: the lens folds the image), or None when it increases up to the radius whose
    image reaches ``r_edge`` (the sensor's corner): the distortion is one-to-one over the
    sensor. Sampled at 1e-4 of r_edge."""
    k1, k2, _, _, k3 = (float(c) for c in distortion)
    r = np.linspace(0.0, 2.0 * r_edge, 20001)
    r2 = r * r
    rd = r * (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)))
    slope = 1.0 + r2 * (3.0 * k1 + r2 * (5.0 * k2 + r2 * 7.0 * k3))  # d r_d / d r
    reach = np.flatnonzero(rd >= r_edge)
    end = reach[0] if reach.size else r.size
    bad = np.flatnonzero(slope[:end] <= 0.0)
    if bad.size:
        return float(r[bad[0]])
    return None if reach.size else float(r[np.argmax(rd)])
