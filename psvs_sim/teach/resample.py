"""Resampling a recorded path (70 ms) to the replay cycle (28 ms).

Positions go through a cubic spline, orientations through piecewise spherical linear
interpolation (``scipy.spatial.transform.Slerp``). A speed factor ``F`` replays the path
``F`` times faster: replay time ``tau = (t - t0) / F``. The output is on an exact grid
``tau_k = k * cycle_s``; the last grid point at or past the end repeats the final pose, so
the replay ends exactly where the recording ended.

Two modes:

* ``smooth=False``: the interpolating cubic spline (``CubicSpline``, zero end velocities:
  the operator holds still at both ends) and slerp between the recorded orientations; the
  result passes through every sample.
* ``smooth=True`` (what replay uses): the recorded samples carry the hand's tremor and the
  sensor's noise, whose accelerations are far beyond an industrial arm's (0.2 mm at 10 Hz is
  0.8 m/s^2). Positions go through the cubic *smoothing* spline
  (:func:`psvs_sim.teach.smoothing.smoothing_spline`, SciPy's ``make_smoothing_spline`` in
  linear time, its weight chosen per axis by generalised cross-validation, i.e. from the
  data's own noise level), and the orientations are smoothed
  as unit quaternions (signs made continuous, the components smoothed together, at least as
  much as generalised cross-validation asks and enough for an angular jerk below
  ``max_angular_jerk`` (0.3 rad/s^3: the orientation noise of rendered images, 0.4 deg, is
  otherwise several times the arm's jerk limits behind the lever of the taught tool), then
  renormalised) and joined by ``scipy.spatial.transform.RotationSpline`` (continuous angular
  rate and acceleration: slerp's rate steps at every knot would become joint acceleration
  spikes behind the 0.65 m lever of the taught tool).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from psvs_sim.progress import Progress
from psvs_sim.teach.smoothing import MIN_SAMPLES, SmoothingProblem, smoothing_spline
from psvs_sim.validation import finite_array, positive

#: Fewest samples the smoothing spline accepts; shorter paths are interpolated.
MIN_SMOOTHING_SAMPLES = MIN_SAMPLES
#: Steps of the smoothing in :func:`resample_poses`' progress: three positions, four
#: quaternion components, the jerk-bounded orientation, the rotation spline.
SMOOTHING_STEPS = 9


def least_smoothing_spline(x, y, max_acceleration: float | None, max_jerk: float, lam0: float = 1e-12):
    """The cubic smoothing spline of ``y(x)`` (:mod:`psvs_sim.teach.smoothing`) with the smallest
    weight ``lam >= lam0`` whose second derivative (at the knots) and third derivative
    (piecewise constant) stay within the bounds, for every column of ``y``.

    ``lam`` is bisected in log10 between ``lam0`` and 1e6 (14 halvings: within 0.3 % of the
    boundary); if even 1e6 is not enough, that spline is returned. Fewer than
    :data:`MIN_SMOOTHING_SAMPLES` points (too few to tell noise from motion) get the
    interpolating cubic spline, bounds unchecked: the caller checks what it needs.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(x) < MIN_SMOOTHING_SAMPLES:
        return CubicSpline(x, y)
    prob = SmoothingProblem(x)
    cols = y.reshape(len(x), -1)
    h = prob.h[:, None]

    def fit(lam):
        # A cubic spline's second derivative is linear between the knots and its third
        # constant: the knots' values and their differences are the extremes.
        g, second = prob.knots(cols, lam)
        ok = np.max(np.abs(np.diff(second, axis=0) / h)) <= max_jerk
        if max_acceleration is not None:
            ok = ok and np.max(np.abs(second)) <= max_acceleration
        return ok, (g, second)

    lo, hi = np.log10(lam0), 6.0
    ok, best = fit(10.0**lo)
    if not ok:
        found = None
        for _ in range(14):
            m = 0.5 * (lo + hi)
            ok, cand = fit(10.0**m)
            if ok:
                hi, found = m, cand
            else:
                lo = m
        best = found if found is not None else fit(10.0**hi)[1]
    g, second = best
    return prob.spline(g.reshape(y.shape), second.reshape(y.shape))


def _continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions lie in the same hemisphere (q and -q are one rotation)."""
    # A sign changes whenever a neighbour's dot product is negative: the product of those
    # changes so far is each quaternion's sign. (A dot product of exactly 0, a half turn
    # between samples, keeps the sign: either choice is as near.)
    flips = np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0)
    return q * np.concatenate([[1.0], np.cumprod(flips)])[:, None]


def grid_length(duration_s: float, cycle_s: float) -> int:
    """Points of the replay grid ``k * cycle_s`` over ``duration_s``: through the first at or past the end."""
    return int(np.ceil(duration_s / cycle_s - 1e-9)) + 1


def resample_poses(t_s, poses, cycle_s: float = 0.028, speed: float = 1.0, smooth: bool = False,
                   max_angular_jerk: float = 0.3, at_samples: bool = False, progress: Progress | None = None):
    """(tau (M,), poses (M, 4, 4)) on the replay grid from recorded times (N,) and poses (N, 4, 4).

    ``tau`` starts at 0 (the first recorded sample). Without ``smooth`` both interpolants pass
    through the samples, so a grid point on a recorded time reproduces that recorded pose.
    ``at_samples``: also return the resampled path at the recorded samples' own times
    (N, 4, 4), what a check of the smoothing against the samples needs. ``progress``: a
    reporter that the smoothing advances by :data:`SMOOTHING_STEPS` steps (a long path's
    fits take a while).
    """
    bar = progress if progress is not None else Progress("resample", SMOOTHING_STEPS, enabled=False)
    t = finite_array(t_s, "t_s", (None,))
    P = finite_array(poses, "poses", (len(t), 4, 4))
    cycle = positive(cycle_s, "replay cycle_s")
    speed = positive(speed, "speed factor")
    tau_rec = (t - t[0]) / speed
    n = grid_length(tau_rec[-1], cycle)
    tau = np.arange(n) * cycle
    tq = np.minimum(tau, tau_rec[-1])
    if at_samples:
        tq = np.concatenate([tq, tau_rec])
    rotations = Rotation.from_matrix(P[:, :3, :3])
    if smooth and len(t) >= MIN_SMOOTHING_SAMPLES:
        positions = np.empty((len(tq), 3))
        for k in range(3):
            positions[:, k] = smoothing_spline(tau_rec, P[:, k, 3])(tq)
            bar.update(text=f"smoothing: position {'xyz'[k]}")
        quat = _continuous_quaternions(rotations.as_quat())
        gcv = np.empty_like(quat)
        for k in range(4):
            gcv[:, k] = smoothing_spline(tau_rec, quat[:, k])(tau_rec)
            bar.update(text=f"smoothing: quaternion {'xyzw'[k]}")
        # |d^3 q / dt^3| of a unit quaternion is about half the angular jerk (small rates), and
        # the bound holds per component: four components within j/4 keep the norm within j/2.
        stiff = least_smoothing_spline(tau_rec, quat, None, 0.25 * max_angular_jerk)(tau_rec)
        bar.update(text="smoothing: orientation within the jerk bound")
        # Whichever is smoother (farther from the data): GCV for noise, the bound for the arm.
        quat = stiff if np.sum((stiff - quat) ** 2) > np.sum((gcv - quat) ** 2) else gcv
        rotations = Rotation.from_quat(quat / np.linalg.norm(quat, axis=1, keepdims=True))
        orientations = RotationSpline(tau_rec, rotations)(tq)
        bar.update(text="smoothing: rotation spline")
    else:
        positions = CubicSpline(tau_rec, P[:, :3, 3], bc_type="clamped")(tq)
        orientations = Slerp(tau_rec, rotations)(tq)
    out = np.tile(np.eye(4), (len(tq), 1, 1))
    out[:, :3, 3] = positions
    out[:, :3, :3] = orientations.as_matrix()
    if at_samples:
        return tau, out[:n], out[n:]
    return tau, out
