"""Projection of 3-D points (camera frame, metres) into the two views of the PSVS.

* :func:`project_pinhole`: each view as a pinhole camera at its virtual optical centre
  (``PSVSConfig.centres_m``), the model the renderer and the paper's equations use.
* :func:`project_exact`: the ground truth without the pinhole approximation of the plate.
  The left view is exact as a pinhole (two first-surface reflections = a translation).
  For the right view the point is unfolded through mirrors (4)-(3) (a translation) and
  the real camera ray whose refracted exit from the splitter plate passes through it is
  solved with Snell's law; the pixel is that ray's.

A built PSVS (``PSVSConfig`` tolerances): each view is unfolded through its mirror
planes as built (``PSVSConfig.unfolding``, a rigid motion instead of a translation), the
plate has its built normal and thickness, and the pixel of a camera-frame ray goes through
the lens and the tilted sensor (:func:`psvs_sim.optics.lens.lens_pixel`). The mirror
apertures of the visibility test stay the drawing's (a tilt of a few tenths of a
milliradian moves a ray's hit on a mirror by some hundredths of a millimetre, against a
2 mm margin).

Both return a :class:`Projection` ``(uv, visible)``: ``uv`` (2, N, 2) pixels indexed by view
(0 = left, 1 = right), NaN where no ray exists (point at or behind the view's camera
plane); ``visible`` (2, N) is True where the pixel lies on the sensor
(-0.5 <= u <= W - 0.5, -0.5 <= v <= H - 0.5), the point lies beyond the housing front
and, for the exact projection, the ray meets every mirror face within its finite size.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.jit import kernel_input, njit
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.kernel_terms import ProjectionTables, through
from psvs_sim.optics.lens import lens_pixel

VIEWS = ("left", "right")


class Projection(NamedTuple):
    uv: np.ndarray  # (2, N, 2) pixels, view 0 = left, 1 = right
    visible: np.ndarray  # (2, N) bool


def camera_points(points_cam) -> np.ndarray:
    """(3, N) float array (rows x, y, z) from (3,) or (N, 3) input, checked finite."""
    try:
        p = np.asarray(points_cam, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(f"points_cam must be numeric (3,) or (N, 3), got {type(points_cam).__name__}") from None
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidInputError(f"points_cam must have shape (3,) or (N, 3), got {np.shape(points_cam)}")
    if not np.isfinite(p).all():
        raise InvalidInputError("points_cam has a non-finite entry (NaN or inf)")
    return p.T


@njit
def ray_pixel(K, dx, dy, dz, ahead, u_hi, v_hi):
    """Pixel (u, v) of the camera-frame ray direction (dx, dy, dz) through the intrinsics
    K (3, 3): (u, v, 1) ~ K d, and whether it lies on the sensor
    (-0.5 <= u <= u_hi = W - 0.5, -0.5 <= v <= v_hi = H - 0.5); NaN and off where ``ahead``
    is False (no ray)."""
    if not ahead:
        return np.nan, np.nan, False
    w = K[2, 0] * dx + K[2, 1] * dy + K[2, 2] * dz
    u = (K[0, 0] * dx + K[0, 1] * dy + K[0, 2] * dz) / w
    v = (K[1, 0] * dx + K[1, 1] * dy + K[1, 2] * dz) / w
    return u, v, u >= -0.5 and u <= u_hi and v >= -0.5 and v <= v_hi


@njit
def _sensor_kernel(K, dist, M, d, ahead, u_hi, v_hi, lens):
    """:func:`ray_pixel` of the columns of d (3, 2N), or :func:`lens_pixel` through the lens
    ``dist`` and the sensor tilt ``M`` when ``lens``, as (2, N, 2) pixels and (2, N) flags."""
    npts = d.shape[1] // 2
    uv, on = np.empty((2, npts, 2)), np.empty((2, npts), np.bool_)
    for view in range(2):
        for k in range(npts):
            r = view * npts + k
            if lens:
                u, v, o = lens_pixel(K, dist, M, d[0, r], d[1, r], d[2, r], ahead[r], u_hi, v_hi)
            else:
                u, v, o = ray_pixel(K, d[0, r], d[1, r], d[2, r], ahead[r], u_hi, v_hi)
            uv[view, k, 0], uv[view, k, 1], on[view, k] = u, v, o
    return uv, on


#: What :func:`_sensor_kernel` is given for a lens it does not model (it reads neither).
_NO_LENS, _NO_TILT = np.zeros(5), np.eye(3)


def _sensor(config: PSVSConfig, d: np.ndarray, ahead: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (2, N, 2) and on-sensor flags (2, N) of the camera-frame ray directions
    d (3, 2N) (left views, then right views); NaN pixels where ``ahead`` is False
    (:func:`ray_pixel`, or :func:`lens_pixel` for a lens that distorts or a tilted sensor).
    The pixels are contiguous (view, point, u/v), as OpenCV takes them."""
    lens = config.has_lens_model
    dist = kernel_input(np.asarray(config.lens_distortion)) if lens else _NO_LENS
    tilt = kernel_input(config.sensor_tilt_matrix) if lens else _NO_TILT
    return _sensor_kernel(config.kernel_K, dist, tilt, kernel_input(d), kernel_input(ahead, np.bool_),
                          config.width_px - 0.5, config.height_px - 0.5, lens)


def project_pinhole(config: PSVSConfig, points_cam) -> Projection:
    """Pinhole projection into both virtual cameras: uv = K (P - O_view), visible where on
    the sensor and beyond the housing front (no mirror-aperture test: the pinhole model
    has no mirrors). A built PSVS: uv = lens(R_view^T (P - O_view)) with the virtual
    cameras' rotations and the lens model."""
    return project_pinhole_unchecked(config, camera_points(points_cam).T)


def project_pinhole_unchecked(config: PSVSConfig, points_cam: np.ndarray) -> Projection:
    """:func:`project_pinhole` without input checks, for hot loops whose points are known
    good: ``points_cam`` a finite (N, 3) float array."""
    if not config.is_ideal:
        return _project_built_pinhole(config, points_cam)
    tab = config.projection_tables
    return Projection(*_pinhole_kernel(kernel_input(points_cam), config.kernel_K, tab.centres,
                                       config.width_px - 0.5, config.height_px - 0.5, float(config.housing_front_m)))


def _project_built_pinhole(config: PSVSConfig, points_cam: np.ndarray) -> Projection:
    p = np.asarray(points_cam, float).T
    d = np.concatenate([T[:3, :3].T @ (p - T[:3, 3:]) for T in config.virtual_camera_poses().values()], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv, vis = _sensor(config, d, d[2] > 0.0)
    vis &= p[2] > config.housing_front_m
    return Projection(uv, vis)


@njit
def _pinhole_kernel(p, K, centres, u_hi, v_hi, front):
    """Pixels (2, N, 2) and visibility (2, N) of the points ``p`` (N, 3) in the pinhole
    views at ``centres`` (2, 3): :func:`ray_pixel` of P - O_view, visible when on the
    sensor and P beyond the housing front (z > ``front``)."""
    npts = p.shape[0]
    uv, vis = np.empty((2, npts, 2)), np.empty((2, npts), np.bool_)
    for view in range(2):
        for k in range(npts):
            dx, dy, dz = p[k, 0] - centres[view, 0], p[k, 1] - centres[view, 1], p[k, 2] - centres[view, 2]
            u, v, on = ray_pixel(K, dx, dy, dz, dz > 0.0, u_hi, v_hi)
            uv[view, k, 0], uv[view, k, 1], vis[view, k] = u, v, on and p[k, 2] > front
    return uv, vis


_EXTRA_NEWTON_STEPS = 12


def _newton_step(T, alpha, beta, n2, n2m1):
    """Newton step h / h' of :func:`_solve_plate`."""
    D = n2 + n2m1 * (T * T)
    sD = np.sqrt(D)
    return (T - beta + alpha * (T / sD)) / (1.0 + alpha * n2 / (D * sD))


def mirrors_serve_image(config: PSVSConfig) -> bool:
    """Whether the mirrors (sized for the field of view 2a) pass the rays of every pixel of
    the sensor in both views; if not, :func:`project_exact` flags the vignetted points."""
    return config.projection_tables.faces is None


def _solve_plate(tab: ProjectionTables, q: np.ndarray):
    """Real-camera ray directions d (3, N) whose exit from the splitter plate passes
    through the points q (3, N) (already unfolded through mirrors (4)-(3)); also the unit
    vectors e (3, N) and T = tan(theta) for :func:`_exit_offset`, and where a solution exists.

    The ray, the plate normal n and q are coplanar. In that plane, with xi and zeta the
    components of q perpendicular and parallel to n, a ray at incidence theta leaves the
    plate at thickness * (tan theta_r, 1) along (sin theta, cos theta). With T = tan theta,
    Snell (eq. 9) gives tan theta_r = g(T) = T / sqrt(D), D = n^2 + (n^2 - 1) T^2, and the
    exit line passes through q when
        h(T) = T - beta + alpha g(T) = 0,  alpha = d / (zeta - d), beta = xi / (zeta - d),
        h'(T) = 1 + alpha n^2 / D^(3/2).
    Three fixed-point steps T <- beta - alpha g(T) (a contraction by alpha n^2 / D^1.5,
    a few 1e-2 at the housing front), the first with the axis's g, leave an error below
    2e-7 anywhere beyond the housing front; one Newton step (quadratic, constant
    |h''/2h'| ~ 1e-3) then brings it below 1e-15. Solved where the point lies beyond the
    plate (zeta > d) and the Newton step is below 1e-6 (so that the remaining error is
    below ~1e-14); otherwise (points far outside the field of view) further Newton steps
    follow. Call inside np.errstate.
    """
    dp, n2, n2m1 = tab.dp, tab.n2, tab.n2m1
    zeta = tab.n @ q
    perp = q - tab.n_col * zeta
    xi = np.sqrt((perp * perp).sum(axis=0))
    zp = zeta - dp
    alpha, beta = dp / zp, xi / zp
    # Three fixed-point steps T <- beta - alpha g(T), the first with the optical axis's g.
    T = beta - alpha * tab.g_axis
    T = beta - alpha * (T / np.sqrt(n2 + n2m1 * (T * T)))
    T = beta - alpha * (T / np.sqrt(n2 + n2m1 * (T * T)))
    step = _newton_step(T, alpha, beta, n2, n2m1)
    T = T - step
    ok = np.abs(step) <= 1e-6
    if not ok.all():  # points far outside the field of view (or not beyond the plate)
        ahead = zp > 0.0
        for _ in range(_EXTRA_NEWTON_STEPS):
            step = _newton_step(T, alpha, beta, n2, n2m1)
            T = T - step
            ok = np.abs(step) <= 1e-6
            if ok[ahead].all():
                break
    ok &= zp > 0.0
    e = perp * (1.0 / np.maximum(xi, 1e-300))  # xi = 0 (q on the normal): perp = 0, T = 0, d = n
    return e * T + tab.n_col, e, T, ok


def _exit_offset(tab: ProjectionTables, e: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Offsets (3, N) of the exit lines: thickness * (tan theta_r e + n)."""
    return e * (tab.dp * T / np.sqrt(tab.n2 + tab.n2m1 * (T * T))) + tab.dp * tab.n_col


def project_exact(config: PSVSConfig, points_cam) -> Projection:
    """Exact projection: mirrors unfolded for both views, Snell's law through the plate
    for the right view (converged to machine precision), finite mirror apertures and the
    housing front checked for visibility."""
    p = camera_points(points_cam)
    tab = config.projection_tables
    npts = p.shape[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        if tab.unfold is None:
            d_left, q = p - tab.t_left, p - tab.t_right
        else:
            (A_left, A_right) = tab.unfold
            d_left, q = A_left[:3, :3] @ p + A_left[:3, 3:], A_right[:3, :3] @ p + A_right[:3, 3:]
        d_right, e, T, solved = _solve_plate(tab, q)
        d = np.concatenate([d_left, d_right], axis=1)  # (3, 2N): left | right
        ahead = d[2] > 0.0
        ahead[npts:] &= solved
        uv, vis = _sensor(config, d, ahead)
        vis &= p[2] > config.housing_front_m
        if tab.faces is not None:  # mirrors smaller than the image: test every face
            zero = np.zeros_like(d_left)
            vis[0] &= through(tab.faces[0], zero, d_left)
            offset = _exit_offset(tab, e, T)
            vis[1] &= through(tab.faces[1], zero, d_right) & through(tab.faces[2], offset, d_right)
    return Projection(uv, vis)
