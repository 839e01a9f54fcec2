"""Image-based visual servoing (IBVS) on the LED image points of the complex image.

ViSP's ``vpServo`` (``EYEINHAND_CAMERA``) with one ``vpFeaturePoint`` per LED and view,
adapted to the PSVS's two virtual cameras:

* Features ``s``: the normalised image coordinates ``x = (u - cx) / f``, ``y = (v - cy) / f``
  of the LEDs in the left view (LEDs 0, 1, 2), then in the right view (12 values for the
  three LEDs). Both views share the intrinsics ``K`` of the real camera.
* Desired features ``s*``: the LEDs at the goal pose ``T_cam_tob_desired`` projected through
  the virtual pinholes (:func:`psvs_sim.optics.project_pinhole`, the model the fast sensor
  draws and the paper's reconstruction inverts).
* ``vpFeaturePoint``'s interaction matrix of a point at depth ``Z`` in a view camera, for
  that camera's twist ``(v, w)`` in its own axes (``ds/dt = L (v, w)``, static point)::

      L_x = [-1/Z,    0, x/Z,    x y, -(1 + x^2),  y]
      L_y = [   0, -1/Z, y/Z, 1 + y^2,      -x y, -x]

* From a view to the real camera. The virtual cameras are pure translations of the real
  camera by ``c = PSVSConfig.centres_m[view]`` (the mirrors are on the PSVS, so they move
  with it). With the twist convention of this package (:mod:`psvs_sim.control.pbvs`:
  the real camera's linear velocity ``v`` of its origin and angular velocity ``w``, both in
  the real camera's axes), the view camera's origin, the body point ``c``, moves at
  ``v + w x c``, with the same ``w`` and the same axes, so its twist is::

      (v_view, w_view) = W_c (v, w),   W_c = [[I, -[c]x], [0, I]]   (v + w x c = v - c x w)

  and the rows of that view in the real camera's twist are ``L W_c``. The 12 x 6 matrix
  stacks both views' rows.
* Depth: ``Z`` of an LED in a view is its camera-frame ``z`` from the PSVS's own
  reconstruction of the pair (eqs. 12-19, :func:`psvs_sim.optics.reconstruct`) minus the
  view centre's ``z``; ``Z*`` the same at the goal.
* ``L`` at the current features and depths (``interaction="current"``, ViSP's
  ``CURRENT``), at the desired ones (``"desired"``, ``DESIRED``) or the mean of both
  (``"mean"``, ViSP's ``MEAN``: ``(L + L*) / 2``).
* Control law ``v = -lambda L^+ (s - s*)`` (``L^+`` the Moore-Penrose pseudo-inverse; the
  three LEDs of the two views give ``L`` full column rank). ``lambda`` is a float or an
  :class:`psvs_sim.control.pbvs.AdaptiveGain` on ``|s - s*|_inf`` (as ViSP).

The twist goes through the same path as PBVS's (:func:`psvs_sim.control.pbvs.saturate_twist`,
the env's twist action, DLS, Ruckig).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.control.pbvs import gain_value
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import skew, transform_points
from psvs_sim.optics.projection import VIEWS, project_pinhole
from psvs_sim.optics.reconstruction import reconstruct
from psvs_sim.validation import finite_array, pose_matrix

INTERACTIONS = ("current", "desired", "mean")


def normalised(config, uv) -> np.ndarray:
    """Normalised image coordinates (2, N, 2) ``(x, y) = ((u - cx) / f, (v - cy) / f)`` of
    the pixels ``uv`` (2, N, 2) [view, LED]."""
    cx, cy = config.principal_point
    return (np.asarray(uv, dtype=float) - np.array([cx, cy])) / config.f_px


def view_depths(config, points_cam) -> np.ndarray:
    """(2, N) depths ``Z = z - c_z`` of camera-frame points (N, 3) in the left and right view cameras."""
    p = np.asarray(points_cam, dtype=float)
    return np.stack([p[:, 2] - config.centres_m[view][2] for view in VIEWS])


def view_twist_matrix(c) -> np.ndarray:
    """``W_c`` (6, 6): the twist of a camera translated by ``c`` (real camera frame) from the
    real camera's twist, ``(v + w x c, w)`` (module docstring)."""
    W = np.eye(6)
    W[:3, 3:] = -skew(np.asarray(c, dtype=float))
    return W


def point_interaction(xy, Z) -> np.ndarray:
    """``vpFeaturePoint`` rows (2N, 6) of the points ``xy`` (N, 2) at depths ``Z`` (N,), for
    the twist of the camera that sees them (rows x0, y0, x1, y1, ...)."""
    xy = np.asarray(xy, dtype=float)
    x, y, iz = xy[:, 0], xy[:, 1], 1.0 / np.asarray(Z, dtype=float)
    L = np.empty((2 * len(x), 6))
    L[0::2] = np.column_stack([-iz, np.zeros_like(x), x * iz, x * y, -(1.0 + x * x), y])
    L[1::2] = np.column_stack([np.zeros_like(x), -iz, y * iz, 1.0 + y * y, -x * y, -x])
    return L


def interaction_matrix(config, xy, Z) -> np.ndarray:
    """The (4N, 6) interaction matrix of the features ``xy`` (2, N, 2) [view, LED] at the
    view depths ``Z`` (2, N), for the real camera's twist: each view's
    :func:`point_interaction` times its :func:`view_twist_matrix`."""
    return np.vstack([point_interaction(xy[k], Z[k]) @ view_twist_matrix(config.centres_m[view])
                      for k, view in enumerate(VIEWS)])


@dataclass(frozen=True)
class IBVSGoal:
    """The desired features of a goal pose: ``xy`` (2, N, 2), depths ``Z`` (2, N), ``L*``."""

    xy: np.ndarray
    Z: np.ndarray
    L: np.ndarray

    @classmethod
    def at_pose(cls, config, leds_tob, T_cam_tob_desired) -> "IBVSGoal":
        """The goal of the LEDs ``leds_tob`` (N, 3, TOB frame) seen from ``T_cam_tob_desired``."""
        T = pose_matrix(T_cam_tob_desired, "T_cam_tob_desired")
        p = transform_points(T, finite_array(leds_tob, "leds_tob", (None, 3)))
        proj = project_pinhole(config, p)
        if not proj.visible.all():
            raise InvalidInputError("the goal pose puts an LED outside a view: IBVS needs every LED in both views")
        xy, Z = normalised(config, proj.uv), view_depths(config, p)
        return cls(xy, Z, interaction_matrix(config, xy, Z))


def ibvs_twist(config, uv, goal: IBVSGoal, gain=0.5, interaction: str = "current") -> np.ndarray:
    """Camera twist ``(v, w)`` (m/s, rad/s, real camera frame) from the LED pixels ``uv``
    (2, N, 2) [view, LED] of one frame: ``v = -lambda L^+ (s - s*)`` (module docstring).

    The current depths come from the reconstruction of the pairs (eqs. 12-19) even with
    ``interaction="desired"``, so that a frame that cannot be a target in front of the PSVS
    (non-positive disparity or depth) is an error rather than a twist.
    """
    if interaction not in INTERACTIONS:
        raise InvalidInputError(f"interaction must be one of {list(INTERACTIONS)}, got {interaction!r}")
    uv = finite_array(uv, "uv", goal.xy.shape)
    points = reconstruct(config, uv[0], uv[1])
    Z = view_depths(config, points)
    if not (Z > 0).all():
        raise InvalidInputError(f"the reconstructed LEDs must lie in front of both views, got depths {Z.tolist()} m")
    xy = normalised(config, uv)
    e = (xy - goal.xy).ravel()
    if interaction == "desired":
        L = goal.L
    else:
        L = interaction_matrix(config, xy, Z)
        if interaction == "mean":
            L = 0.5 * (L + goal.L)
    return -gain_value(gain, e) * (np.linalg.pinv(L) @ e)
