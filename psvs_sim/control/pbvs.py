"""Pose-based visual servoing (PBVS), the control law of ViSP's ``vpServo``.

This is exactly what ViSP computes for an eye-in-hand camera (``vpServo::EYEINHAND_CAMERA``)
with the two features ``vpFeatureTranslation(cdMc)`` and ``vpFeatureThetaU(cdRc)``, the
interaction matrix of the current pose (``vpServo::CURRENT``) and its pseudo-inverse:

* ``c*M_c = c*M_o (cM_o)^-1`` is the pose of the current camera frame ``c`` in the desired
  camera frame ``c*`` (``o`` = the observed target, here the TOB).
* Features ``s = (c*t_c, theta*u(c*R_c))``, desired features ``s* = 0``, error ``e = s``.
* Interaction matrix (``de/dt = L v`` for the camera twist ``v = (v, omega)`` expressed in
  the current camera frame)::

      L = [ c*R_c   0   ]      L_w = I + theta/2 [u]x + (1 - sinc(theta) / sinc^2(theta/2)) [u]x^2
          [ 0       L_w ]

* Control law ``v = -lambda L^+ e``. Because ``L_w^-1 theta*u = theta*u``, this reduces to
  ``v = -lambda c*R_c^T c*t_c`` and ``omega = -lambda theta*u``: the camera's straight-line
  path to the goal in the desired frame, and a geodesic rotation, both decaying as
  ``exp(-lambda t)`` for a constant gain.

The gain is a float (constant) or an :class:`AdaptiveGain` (ViSP's ``vpAdaptiveGain``),
evaluated on the infinity norm of ``e`` as ViSP does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import invert_pose, rotation_from_theta_u, skew, theta_u
from psvs_sim.validation import pose_matrix, positive


@dataclass(frozen=True)
class AdaptiveGain:
    """ViSP's adaptive gain: ``lambda(x) = (l0 - linf) exp(-slope0 x / (l0 - linf)) + linf``.

    ``l0`` is the gain at zero error, ``linf`` the gain for a very large error and ``slope0``
    the slope ``-dlambda/dx`` at ``x = 0``; ``x = |e|_inf`` (m and rad mixed, as in ViSP).
    """

    l0: float = 4.0
    linf: float = 0.4
    slope0: float = 30.0

    def __post_init__(self):
        positive(self.l0, "AdaptiveGain.l0")
        positive(self.linf, "AdaptiveGain.linf")
        positive(self.slope0, "AdaptiveGain.slope0", strict=False)
        if self.l0 <= self.linf:
            raise InvalidInputError(f"AdaptiveGain.l0 ({self.l0}) must exceed AdaptiveGain.linf ({self.linf})")

    def __call__(self, error_norm: float) -> float:
        a = self.l0 - self.linf
        return a * float(np.exp(-self.slope0 * error_norm / a)) + self.linf


def gain_value(gain, e: np.ndarray) -> float:
    """The scalar gain for the error ``e``: a constant (float), or adaptive on ``|e|_inf``."""
    if isinstance(gain, float) and 0.0 < gain < np.inf:  # the per-cycle path: skip the full check
        return gain
    if isinstance(gain, AdaptiveGain):
        return gain(float(np.abs(e).max()))
    return positive(gain, "gain")


def pbvs_error(T_cam_tob: np.ndarray, T_cam_tob_desired: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The PBVS error ``e = (c*t_c, theta*u(c*R_c))`` and the pose ``c*M_c`` it comes from."""
    T_cd_c = T_cam_tob_desired @ invert_pose(T_cam_tob)
    return error_of_pose(T_cd_c), T_cd_c


def error_of_pose(T_cd_c: np.ndarray) -> np.ndarray:
    """The PBVS error ``e = (c*t_c, theta*u(c*R_c))`` of ``c*M_c``, the pose of the current
    camera frame in the desired one."""
    return np.concatenate([T_cd_c[:3, 3], theta_u(T_cd_c[:3, :3])])


def _sinc(x: float) -> float:
    return 1.0 - x * x / 6.0 if abs(x) < 1e-8 else float(np.sin(x) / x)


def interaction_matrix(T_cd_c: np.ndarray) -> np.ndarray:
    """The 6x6 interaction matrix ``L`` of the features ``(c*t_c, theta*u(c*R_c))`` at ``c*M_c``."""
    tu = theta_u(T_cd_c[:3, :3])
    theta = float(np.linalg.norm(tu))
    L = np.zeros((6, 6))
    L[:3, :3] = T_cd_c[:3, :3]
    # theta*[u]x = [tu]x, so the series terms are written with tu to stay defined at theta=0.
    U = skew(tu)
    k = 0.0 if theta < 1e-8 else (1.0 - _sinc(theta) / _sinc(theta / 2.0) ** 2) / theta**2
    L[3:, 3:] = np.eye(3) + 0.5 * U + k * (U @ U)
    return L


def pbvs_twist(T_cam_tob, T_cam_tob_desired, gain=0.5) -> np.ndarray:
    """Camera twist ``(v, omega)`` (m/s, rad/s, current camera frame) that servoes the TOB pose.

    ``v = -lambda L^+ e`` with ``e = (c*t_c, theta*u(c*R_c))``, ``c*M_c = T_cam_tob_desired
    (T_cam_tob)^-1`` and ``L`` the interaction matrix of the current pose (see the module
    docstring). ``gain`` is a positive float or an :class:`AdaptiveGain`.
    """
    T = pose_matrix(T_cam_tob, "T_cam_tob")
    Td = pose_matrix(T_cam_tob_desired, "T_cam_tob_desired")
    return pbvs_twist_unchecked(T, Td, gain)


def pbvs_twist_unchecked(T_cam_tob: np.ndarray, T_cam_tob_desired: np.ndarray, gain) -> np.ndarray:
    """:func:`pbvs_twist` without input checks (the per-step path of the simulator).

    ``L`` is block diagonal and invertible for theta < 2 pi, so ``L^+ = L^-1`` and, since
    ``L_w theta*u = theta*u``, ``-lambda L^-1 e = -lambda (c*R_c^T c*t_c, theta*u)``.
    """
    e, T_cd_c = pbvs_error(T_cam_tob, T_cam_tob_desired)
    return _twist(e, T_cd_c[:3, :3], gain)


def twist_from_error(e, gain) -> np.ndarray:
    """The PBVS twist from the error ``e = (c*t_c, theta*u(c*R_c))`` alone (``c*R_c`` = exp(theta*u))."""
    e = np.asarray(e, dtype=float)
    return _twist(e, rotation_from_theta_u(e[3:]), gain)


def _twist(e: np.ndarray, R_cd_c: np.ndarray, gain) -> np.ndarray:
    return np.concatenate((R_cd_c.T @ e[:3], e[3:])) * -gain_value(gain, e)


def saturate_twist(twist: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Scale a twist as a whole (direction kept) so that no axis exceeds its limit."""
    peak = float((np.abs(twist) / limits).max())
    return twist / peak if peak > 1.0 else twist
