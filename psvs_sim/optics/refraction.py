"""Refraction in the beam splitter (1): the paper's first-order formulas (Section III,
eqs. 9-11) and an exact vector ray trace through a tilted parallel plate.

A parallel plate leaves every ray's direction unchanged and displaces it: the exit line
of a ray that enters along unit direction ``v`` from the origin is ``offset(v) + s v``,
whatever the plate's position, so the plate is described by its unit normal (pointing
along the direction of travel), thickness and index only. The offsets of a fan of rays
do not meet in one point (a tilted plate is astigmatic): :func:`convergence_point` gives
the least-squares point closest to all exit lines, the best single optical centre.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.validation import finite_array, finite_vector, in_range, positive


def _index(n: float, name: str = "index") -> float:
    n = positive(n, name)
    if n < 1.0:
        raise InvalidInputError(f"{name} must be >= 1 (refractive index of the plate in air), got {n}")
    return n


def snell_angle(theta_i: float, n_glass: float, n_air: float = 1.0) -> float:
    """Refraction angle theta_r = asin(n_air sin(theta_i) / n_glass), eq. 9 (radians)."""
    theta_i = in_range(theta_i, "theta_i", -np.pi / 2, np.pi / 2)
    s = positive(n_air, "n_air") * np.sin(theta_i) / positive(n_glass, "n_glass")
    if abs(s) > 1.0:
        raise InvalidInputError(f"total internal reflection: n_air sin(theta_i) / n_glass = {s} exceeds 1")
    return float(np.arcsin(s))


def lateral_displacement(thickness: float, theta_i: float, n_glass: float) -> float:
    """Displacement m of a ray crossing a plate, eq. 10: m = d sin(theta_i - theta_r) / cos(theta_r).

    ``theta_i`` is the incidence angle (90 deg minus the angle phi1 between the optical
    axis and the plate; 45 deg in the PSVS). For d = 3 mm, n = 1.5: m = 0.98743 mm.
    """
    d = positive(thickness, "thickness", strict=False)
    theta_r = snell_angle(theta_i, _index(n_glass, "n_glass"))
    return float(d * np.sin(theta_i - theta_r) / np.cos(theta_r))


def axial_shift_eq11(thickness: float, theta_i: float, n_glass: float) -> float:
    """The paper's shift l of the apparent optical centre along the axis, eq. 11:

        l = d / cos(theta_r) * (1 - sin(phi1 + theta_r) + cos(phi1 + theta_r) tan(phi1)),

    phi1 = 90 deg - theta_i the angle between the axis and the plate (signs restored from
    the geometry: l = d (1 - 1/n) at normal incidence is the classic apparent-depth shift,
    which the formula gives for phi1 -> 90 deg). It is a first-order model of an
    astigmatic plate; see :func:`convergence_point`. For d = 3 mm, n = 1.5, theta_i =
    45 deg: l = 1.1339 mm.
    """
    d = positive(thickness, "thickness", strict=False)
    theta_r = snell_angle(theta_i, _index(n_glass, "n_glass"))
    phi1 = np.pi / 2 - theta_i
    if abs(np.cos(phi1)) < 1e-15:  # normal incidence: tan(phi1) in eq. 11 diverges
        raise InvalidInputError("axial_shift_eq11: theta_i = 0 (normal incidence: phi1 = 90 deg, where tan(phi1) diverges)")
    return float(d / np.cos(theta_r) * (1.0 - np.sin(phi1 + theta_r) + np.cos(phi1 + theta_r) * np.tan(phi1)))


def refract(directions: np.ndarray, normal: np.ndarray, eta: float) -> np.ndarray:
    """Vector Snell's law: unit directions (N, 3) crossing an interface with unit ``normal``
    (pointing along the direction of travel), ``eta`` = n_from / n_to. Returns unit (N, 3).

    t = eta v + (cos theta_t - eta cos theta_i) normal, cos theta_i = v . normal.
    """
    cos_i = directions @ normal
    if np.any(cos_i <= 0):
        raise InvalidInputError("refract: every direction must travel along the normal (v . normal > 0)")
    sin2_t = eta**2 * (1.0 - cos_i**2)
    if np.any(sin2_t > 1.0):
        raise InvalidInputError("refract: total internal reflection for some directions")
    return eta * directions + (np.sqrt(1.0 - sin2_t) - eta * cos_i)[:, None] * normal


def trace_plate(directions, normal, thickness: float, index: float, front_point=(0.0, 0.0, 0.0)):
    """Exact trace of rays leaving the origin through a parallel plate.

    The front face passes through ``front_point`` with unit ``normal`` (along the travel
    direction); the back face is ``thickness`` further along the normal. Returns
    ``(entry, exit, inside)``: (N, 3) entry points on the front face, exit points on the
    back face, and unit directions inside the glass. The exit ray is parallel to the
    input ray (both faces are in air).
    """
    v = finite_array(directions, "directions", (None, 3))
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    nrm = finite_vector(normal, "normal", 3)
    nrm = nrm / np.linalg.norm(nrm)
    d = positive(thickness, "thickness", strict=False)
    p0 = finite_vector(front_point, "front_point", 3)
    cos_i = v @ nrm
    if np.any(cos_i <= 0):
        raise InvalidInputError("trace_plate: every ray must travel toward the plate (v . normal > 0)")
    c = p0 @ nrm
    if c <= 0:
        raise InvalidInputError("trace_plate: the plate's front face must lie in front of the origin")
    entry = (c / cos_i)[:, None] * v
    inside = refract(v, nrm, 1.0 / _index(index))
    exit_ = entry + (d / (inside @ nrm))[:, None] * inside
    return entry, exit_, inside


def convergence_point(points, directions) -> np.ndarray:
    """Least-squares point closest to the lines ``points[i] + s directions[i]``:
    minimises the sum of squared perpendicular distances, (sum P_i) x = sum P_i p_i with
    P_i = I - u_i u_i^T. Needs lines that are not all parallel."""
    p = finite_array(points, "points", (None, 3))
    u = finite_array(directions, "directions", (None, 3))
    if len(p) != len(u) or len(p) < 2:
        raise InvalidInputError("convergence_point needs as many points as directions, at least 2")
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    P = np.eye(3)[None] - u[:, :, None] * u[:, None, :]
    A = P.sum(axis=0)
    if np.linalg.cond(A) > 1e12:
        raise InvalidInputError("convergence_point: the lines are (nearly) parallel, no finite convergence point")
    return np.linalg.solve(A, np.einsum("nij,nj->i", P, p))
