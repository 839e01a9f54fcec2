"""Resampling 70 ms samples to the 28 ms replay cycle against analytic motions."""

import numpy as np
import pytest

from psvs_sim.geometry import make_pose, rot_z, rotation_angle
from psvs_sim.teach.resample import resample_poses


def _motion(t):
    # A smooth motion with zero end velocities (what the clamped spline assumes).
    T = t[-1]
    w = 0.5 * (1 - np.cos(np.pi * t / T))
    return np.array([make_pose(rot_z(0.6 * wi), [0.2 * wi, 0.05 * np.sin(2 * np.pi * wi), 0.0]) for wi in w])


def test_grid_timing_ends_and_accuracy():
    t = np.arange(0, 101) * 0.07  # 7 s
    tau, poses = resample_poses(t, _motion(t), 0.028)
    assert np.allclose(np.diff(tau), 0.028, rtol=0, atol=1e-12) and tau[0] == 0.0
    assert tau[-1] >= 7.0 > tau[-2]
    truth = _motion(np.minimum(tau, 7.0))  # the same law on the 28 ms grid (its last point is t = 7 s)
    pos_err = np.linalg.norm(poses[:, :3, 3] - truth[:, :3, 3], axis=1)
    ang_err = [rotation_angle(a[:3, :3].T @ b[:3, :3]) for a, b in zip(poses, truth)]
    assert pos_err.max() < 2e-6  # cubic spline: h^4 error on a 200 mm motion
    assert max(ang_err) < 1e-3  # slerp between 70 ms samples of a slow rotation
    assert np.allclose(poses[-1], _motion(t)[-1]) and np.allclose(poses[0], _motion(t)[0])


def test_samples_are_reproduced_and_speed_factor_compresses_time():
    t = np.arange(0, 51) * 0.07
    P = _motion(t)
    tau, poses = resample_poses(t, P, 0.035, speed=1.0)  # every second grid point is a sample
    assert np.allclose(poses[::2], P, atol=1e-12)
    tau2, poses2 = resample_poses(t, P, 0.028, speed=2.0)
    assert tau2[-1] == pytest.approx(np.ceil(3.5 / 2 / 0.028) * 0.028)
    # Twice as fast: the pose at tau is the one at 2 tau at normal speed (splines are affine invariant).
    tau1, poses1 = resample_poses(t, P, 0.056, speed=1.0)
    assert len(poses1) == len(poses2) and np.allclose(poses2, poses1, atol=1e-12)


def test_least_smoothing_spline_meets_the_bounds_and_keeps_the_signal():
    from psvs_sim.teach.resample import least_smoothing_spline

    t = np.arange(0, 400) * 0.07
    truth = 0.01 * np.sin(2 * np.pi * 0.1 * t)  # jerk amplitude 0.01 (0.2 pi)^3 = 2.5e-3
    y = truth + np.random.default_rng(0).normal(0, 1e-4, t.size)
    sp = least_smoothing_spline(t, y, 0.05, 0.01)
    mid = 0.5 * (t[1:] + t[:-1])
    assert np.max(np.abs(sp(mid, 3))) <= 0.01 and np.max(np.abs(sp(t, 2))) <= 0.05
    assert np.sqrt(np.mean((sp(t) - truth) ** 2)) < 5e-5  # below the 1e-4 noise: it smoothed, not flattened
    # Less smoothing than needed breaks the jerk bound: the interpolant does.
    from scipy.interpolate import CubicSpline

    assert np.max(np.abs(CubicSpline(t, y)(mid, 3))) > 0.01


def test_least_smoothing_spline_is_the_least_smoothing_within_the_bound_or_the_stiffest():
    from scipy.interpolate import make_smoothing_spline

    from psvs_sim.teach.resample import least_smoothing_spline

    t = np.arange(0, 120) * 0.07
    y = 0.01 * np.sin(2 * np.pi * 0.1 * t) + np.random.default_rng(8).normal(0, 1e-4, t.size)
    mid = 0.5 * (t[1:] + t[:-1])

    def peak_jerk(lam):
        return np.max(np.abs(make_smoothing_spline(t, y, lam=lam)(mid, 3)))

    # The boundary weight by an independent 60-step bisection in log10 lam.
    lo, hi = -12.0, 6.0
    for _ in range(60):
        m = 0.5 * (lo + hi)
        lo, hi = (lo, m) if peak_jerk(10.0**m) <= 0.01 else (m, hi)
    got = np.max(np.abs(least_smoothing_spline(t, y, None, 0.01)(mid, 3)))
    # Documented: within 0.3 % of the boundary weight, on the side that keeps the bound (14
    # halvings of 18 decades: 0.25 %). On this seed 13 halvings would end 0.46 % above it.
    assert peak_jerk(10.0**hi * 1.003) <= got <= 0.01
    # A bound no spline meets: the stiffest one tried (lam = 1e6) comes back. SciPy's own
    # answer there is 3.5e-9 off the 50-digit solution of the same problem (mpmath; ours 3e-13).
    stiff = least_smoothing_spline(t, y, None, 0.0)
    np.testing.assert_allclose(stiff(t), make_smoothing_spline(t, y, lam=1e6)(t), rtol=0, atol=1e-8)
