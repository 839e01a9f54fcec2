"""3-D points from corresponding pixels of the two views (paper Section IV, eqs. 12-19).

Notation: x_l = u_left - cx, x_r = u_right - cx, y_l = v_left - cy, y_r = v_right - cy
(pixels), f in pixels, disparity x_l - x_r = u_left - u_right > 0 for every point in
front of the PSVS. The paper's text lost its minus signs; the signs here follow from the
geometry of :mod:`psvs_sim.optics.config` (O1 = (-b/2, 0, -b/2); case 1
O2 = (b/2 + m, 0, -b/2 + l), case 2 O2 = (b/2 + m + l, 0, -b/2)) and are proved by the
round-trip tests. Our ``left`` view is the reflected one; the paper labels the refracted
view left, so its eqs. 13-16 appear here with left and right exchanged.

The equations of one pair are one compiled function (:func:`pair_point`, and
:func:`pair_geometry` with the Jacobian and epipolar residual; :mod:`psvs_sim.jit`) behind
every public function here and perception's candidate-pair kernel.

Non-positive disparity (a point at or behind infinity) has no reconstruction:
``invalid="raise"`` (default) raises InvalidInputError naming the rows,
``invalid="nan"`` returns NaN rows for them.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.jit import kernel_input, njit
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.kernel_terms import PairTerms
from psvs_sim.optics.projection import camera_points
from psvs_sim.validation import finite_array

INVALID_MODES = ("raise", "nan")


def _pixels(uv, name: str) -> np.ndarray:
    a = finite_array(uv, name)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 2:
        raise InvalidInputError(f"{name} must have shape (2,) or (N, 2), got {np.shape(uv)}")
    return a


def _disparity(disp: np.ndarray, invalid: str) -> np.ndarray:
    """``disp`` = u_left - u_right checked positive: an error or NaN rows (``invalid``)."""
    if invalid not in INVALID_MODES:
        raise InvalidInputError(f"invalid must be one of {INVALID_MODES}, got {invalid!r}")
    bad = ~(disp > 0)
    if bad.any():
        if invalid == "raise":
            rows = np.flatnonzero(bad)
            raise InvalidInputError(
                f"disparity u_left - u_right must be > 0, got {disp[rows[:5]].tolist()} at rows {rows[:5].tolist()}"
                + (" ..." if rows.size > 5 else "")
            )
        disp = np.where(bad, np.nan, disp)
    return disp


def reconstruct_case1(uv_left, uv_right, f_px: float, principal_point, b: float, m: float, l: float, invalid: str = "raise") -> np.ndarray:
    """Case 1 (mirrors (3)-(4) b/2 apart; O2 = (b/2 + m, 0, -b/2 + l)), eqs. 12-14:

        z = (f (b + m) - x_r l) / (x_l - x_r) - b/2                          (12)
        x = x_l / f (z + b/2) - b/2     [= x_r / f (z + b/2 - l) + b/2 + m]  (13)
        y = mean(y_l / f (z + b/2), y_r / f (z + b/2 - l))                    (14)

    The mean of eq. 14's two forms halves the noise of y. Returns (N, 3) in metres.
    """
    L, R = _pair(uv_left, uv_right)
    return _points_of(L, R, _disparity(L[:, 0] - R[:, 0], invalid), (f_px, *principal_point, b, b + m, l))


def reconstruct_case2(uv_left, uv_right, f_px: float, principal_point, b: float, m_plus_l: float, invalid: str = "raise") -> np.ndarray:
    """Case 2 (mirrors (3)-(4) b/2 + l apart; O2 = (b/2 + m + l, 0, -b/2)), eqs. 17-19:

        z = f (b + m + l) / (x_l - x_r) - b/2                                 (17)
        x = x_l / f (z + b/2) - b/2     [= x_r / f (z + b/2) + b/2 + m + l]   (18)
        y = (y_l + y_r) / 2 / f (z + b/2)         [y_l = y_r in the model]    (19)

    Returns (N, 3) in metres.
    """
    L, R = _pair(uv_left, uv_right)
    return _points_of(L, R, _disparity(L[:, 0] - R[:, 0], invalid), (f_px, *principal_point, b, b + m_plus_l, 0.0))


@njit
def pair_point(u_left, v_left, u_right, v_right, disp, terms):
    """One pair's point (x, y, z) and depth Z' = z + b/2 from the virtual centres' plane,
    both cases in one form (x_l = u_left - cx, ...; ``disp`` = x_l - x_r):

        Z' = (f B - x_r l) / (x_l - x_r),  x = x_l Z' / f - b/2,  y = (y_l Z' + y_r (Z' - l)) / (2 f)

    case 1: B = b + m and the right view's shift l (eqs. 12-14); case 2: B = b + m + l and
    l = 0 (eqs. 17-19); ``terms`` a :class:`~psvs_sim.optics.kernel_terms.PairTerms`. Compiled
    (:mod:`psvs_sim.jit`): the per-pair core of every reconstruction here and of perception's
    candidate pairs.
    """
    f, cx, cy, b, B, l = terms
    xl, xr = u_left - cx, u_right - cx
    zp = (f * B - xr * l) / disp
    return xl * zp / f - b / 2, 0.5 * ((v_left - cy) * zp + (v_right - cy) * (zp - l)) / f, zp - b / 2, zp


@njit
def pair_geometry(u_left, v_left, u_right, v_right, terms, point, J):
    """:func:`pair_point` (eqs. 12-19) of one pair (disparity u_left - u_right, assumed positive) written
    into ``point`` (3,), its derivatives d point / d (u_left, v_left, u_right, v_right)
    into ``J`` (3, 4) (every entry), and its epipolar residual in pixels returned.

    With d = x_l - x_r: dZ'/dx_l = -Z'/d, dZ'/dx_r = (Z' - l)/d, Z' independent of the rows.
    Residual: reprojecting the point into the virtual pinholes (O1 = (-b/2, 0, -b/2), O2 at
    x = B - b/2, z = l - b/2) gives back both columns exactly (the columns fix Z' and x), so
    only the rows move: v_left' - cy = f y / Z' and v_right' - cy = f y / (Z' - l), i.e.
    residuals |y_l - y_r (Z' - l) / Z'| / 2 and |y_l Z' / (Z' - l) - y_r| / 2 (both
    |y_l - y_r| / 2 in case 2; case 1's eq. 16 vertical disparity is what l brings in).
    """
    f, cx, cy, b, B, l = terms
    disp = u_left - u_right
    x, y, z, zp = pair_point(u_left, v_left, u_right, v_right, disp, terms)
    point[0], point[1], point[2] = x, y, z
    xl, yl, yr = u_left - cx, v_left - cy, v_right - cy
    zr = zp - l  # depth from the right view's centre
    dzl, dzr = -zp / disp, zr / disp
    ym = 0.5 * (yl + yr) / f
    J[0, 0], J[0, 1], J[0, 2], J[0, 3] = (zp + xl * dzl) / f, 0.0, xl * dzr / f, 0.0
    J[1, 0], J[1, 1], J[1, 2], J[1, 3] = ym * dzl, 0.5 * zp / f, ym * dzr, 0.5 * zr / f
    J[2, 0], J[2, 1], J[2, 2], J[2, 3] = dzl, 0.0, dzr, 0.0
    ratio = zr / zp
    e_left = abs(yl - yr * ratio)
    e_right = e_left / abs(ratio)
    return 0.5 * (e_left if e_left >= e_right else e_right)  # NaN when either is NaN, as np.maximum


@njit
def _points_kernel(L, R, disp, terms):
    """(N, 3) :func:`pair_point` of the rows of L, R (N, 2) with the disparities ``disp``."""
    P = np.empty((L.shape[0], 3))
    for k in range(L.shape[0]):
        P[k, 0], P[k, 1], P[k, 2], _ = pair_point(L[k, 0], L[k, 1], R[k, 0], R[k, 1], disp[k], terms)
    return P


def _points_of(L, R, disp, terms) -> np.ndarray:
    """(N, 3) :func:`pair_point` of (N, 2) pixel arrays with the disparities ``disp`` (N,)
    and ``terms`` (f, cx, cy, b, B, l)."""
    terms = PairTerms(*map(float, terms))  # one compiled signature: float64 arrays, a PairTerms of floats
    return _points_kernel(kernel_input(L), kernel_input(R), kernel_input(disp), terms)


def _pair(uv_left, uv_right) -> tuple[np.ndarray, np.ndarray]:
    L, R = _pixels(uv_left, "uv_left"), _pixels(uv_right, "uv_right")
    if L.shape != R.shape:
        raise InvalidInputError(f"uv_left and uv_right must have the same shape, got {L.shape} and {R.shape}")
    return L, R


def reconstruct(config: PSVSConfig, uv_left, uv_right, invalid: str = "raise") -> np.ndarray:
    """(N, 3) points in the camera frame from corresponding pixels, with the paper's
    equations for ``config.case`` and the virtual centres of the config (so it honours
    ``centre_model``)."""
    L, R = _pair(uv_left, uv_right)
    return reconstruct_pairs(config, L, R, _disparity(L[:, 0] - R[:, 0], invalid))


def reconstruct_pairs(config: PSVSConfig, L: np.ndarray, R: np.ndarray, disparity: np.ndarray | None = None) -> np.ndarray:
    """:func:`reconstruct` without input checks, for hot loops whose pixels are known good:
    ``L``, ``R`` finite (N, 2) float arrays; ``disparity`` (default ``L[:, 0] - R[:, 0]``)
    must be positive (a non-positive one gives a point at z <= -b/2 or inf, not an error)."""
    disp = L[:, 0] - R[:, 0] if disparity is None else disparity
    return _points_of(L, R, disp, config.pair_terms)


def vertical_disparity(config: PSVSConfig, points_cam) -> np.ndarray:
    """Eq. 16: v_left - v_right = f y / (z + b/2) - f y / (z + b/2 - l) = -f y l / ((z + b/2)(z + b/2 - l))
    in pixels, (N,), for the config's virtual centres (l = O2z - O1z: zero in case 2).
    The right view is magnified by (z + b/2) / (z + b/2 - l) (:func:`magnification_ratio`)."""
    p = camera_points(points_cam)
    z1, z2 = config.centres_m["left"][2], config.centres_m["right"][2]
    dl, dr = p[2] - z1, p[2] - z2
    if np.any(dl <= 0) or np.any(dr <= 0):
        raise InvalidInputError("vertical_disparity: every point must lie in front of both virtual cameras")
    l = z2 - z1
    return -config.f_px * p[1] * l / (dl * dr)


def magnification_ratio(config: PSVSConfig, z) -> np.ndarray:
    """Magnification of the right view relative to the left at depth z: (z - O1z) / (z - O2z)."""
    z = finite_array(z, "z")
    return (z - config.centres_m["left"][2]) / (z - config.centres_m["right"][2])


def depth_error(config: PSVSConfig, z, dd_px) -> np.ndarray:
    """First-order depth error |dZ| = Z'^2 |dd| / (f b') of a disparity error dd (pixels),
    with Z' = z + b/2 the depth from the virtual centres' plane and b' the effective
    baseline (exact to first order in case 2; case 1 adds terms of order l / Z')."""
    z = finite_array(z, "z")
    dd = finite_array(dd_px, "dd_px")
    zp = z - config.centres_m["left"][2]
    if np.any(zp <= 0):
        raise InvalidInputError("depth_error: z must lie in front of the virtual cameras (z > -b/2)")
    return zp**2 * np.abs(dd) / (config.f_px * config.effective_baseline_m)
