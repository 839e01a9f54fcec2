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
    # Exactly the weight of the 14-halving grid (steps of 18 / 2^14 decades from 1e-12) just
    # above the boundary: on this seed 15 halvings would end one half-step lower.
    step = 18.0 / 2**14
    m14 = -12.0 + step * np.ceil((hi + 12.0) / step)
    # (6e-15: 3x the 1.8e-15 measured between teach.smoothing's banded solve and SciPy's)
    np.testing.assert_allclose(least_smoothing_spline(t, y, None, 0.01)(t),
                               make_smoothing_spline(t, y, lam=10.0**m14)(t), rtol=0, atol=6e-15)
    # A bound no spline meets: the stiffest one tried (lam = 1e6) comes back. SciPy's own
    # answer there is 3.5e-9 off the 50-digit solution of the same problem (mpmath; ours 3e-13).
    stiff = least_smoothing_spline(t, y, None, 0.0)
    np.testing.assert_allclose(stiff(t), make_smoothing_spline(t, y, lam=1e6)(t), rtol=0, atol=1e-8)


def test_least_smoothing_spline_interpolates_paths_too_short_to_smooth():
    from scipy.interpolate import CubicSpline

    from psvs_sim.teach.resample import MIN_SMOOTHING_SAMPLES, least_smoothing_spline

    # Documented: fewer than 5 samples get the interpolating cubic spline, bounds unchecked
    # (a zero jerk bound no cubic through these samples meets); 5 are smoothed to the bound.
    rng = np.random.default_rng(3)
    for n in (2, 3, MIN_SMOOTHING_SAMPLES - 1):
        t = np.arange(n) * 0.07
        y = rng.normal(0.0, 1e-3, n)
        sp = least_smoothing_spline(t, y, 0.0, 0.0)
        np.testing.assert_allclose(sp(t), y, rtol=0, atol=1e-15)
        np.testing.assert_allclose(sp(t + 0.01), CubicSpline(t, y)(t + 0.01), rtol=0, atol=1e-15)
    t = np.arange(MIN_SMOOTHING_SAMPLES) * 0.07
    y = rng.normal(0.0, 1e-3, t.size)
    mid = 0.5 * (t[1:] + t[:-1])
    assert np.max(np.abs(CubicSpline(t, y)(mid, 3))) > 1.0  # the interpolant's jerk is far off the bound
    assert np.max(np.abs(least_smoothing_spline(t, y, None, 1.0)(mid, 3))) <= 1.0


def test_least_smoothing_spline_keeps_the_least_weight_when_the_bounds_hold():
    from scipy.interpolate import make_smoothing_spline

    from psvs_sim.teach.resample import least_smoothing_spline

    # Bounds every spline meets: the result is the spline of the least weight lam0 = 1e-12
    # itself (a weight 3x smaller moves it by 1e-11 here).
    t = np.arange(0, 120) * 0.07
    y = 0.01 * np.sin(2 * np.pi * 0.1 * t) + np.random.default_rng(8).normal(0, 1e-4, t.size)
    got = least_smoothing_spline(t, y, 1e9, 1e9)(t)
    np.testing.assert_allclose(got, make_smoothing_spline(t, y, lam=1e-12)(t), rtol=0, atol=1e-15)
    assert np.max(np.abs(make_smoothing_spline(t, y, lam=1e-12 / 3)(t) - got)) > 1e-12
    # The bounds are inclusive: peaks exactly at them are within them (the same spline again;
    # the peaks of the spline it returns, which rounds as its own check does: SciPy's differ
    # in the last bits).
    mid = 0.5 * (t[1:] + t[:-1])
    least = least_smoothing_spline(t, y, 1e9, 1e9)
    acc, jerk = np.max(np.abs(least(t, 2))), np.max(np.abs(least(mid, 3)))
    for bounds in ((acc, 1e9), (None, jerk), (acc, jerk)):
        np.testing.assert_array_equal(least_smoothing_spline(t, y, *bounds)(t), least(t))


def test_least_smoothing_spline_meets_an_acceleration_bound_alone():
    from scipy.interpolate import CubicSpline

    from psvs_sim.teach.resample import least_smoothing_spline

    # The jerk bound out of play (1e9): the acceleration bound alone decides the weight. The
    # true peak acceleration is 0.01 (0.2 pi)^2 = 3.9e-3; the 1e-4 noise gives the
    # interpolant far more.
    t = np.arange(0, 120) * 0.07
    truth = 0.01 * np.sin(2 * np.pi * 0.1 * t)
    y = truth + np.random.default_rng(8).normal(0, 1e-4, t.size)
    assert np.max(np.abs(CubicSpline(t, y)(t, 2))) > 0.1
    sp = least_smoothing_spline(t, y, 0.01, 1e9)
    assert np.max(np.abs(sp(t, 2))) <= 0.01
    assert np.sqrt(np.mean((sp(t) - truth) ** 2)) < 1e-4  # it smoothed the noise, not the motion


def test_replay_grid_starts_at_the_first_sample_with_the_28_ms_default_cycle():
    # A recording whose clock starts at 12.6 s: tau counts from the first sample (documented),
    # so the replay is the one of the same recording timed from 0, on the 28 ms default grid.
    t = np.arange(0, 51) * 0.07
    P = _motion(t)
    tau, poses = resample_poses(t + 12.6, P)
    tau0, poses0 = resample_poses(t, P, 0.028)
    assert tau[0] == 0.0 and np.allclose(np.diff(tau), 0.028, rtol=0, atol=1e-12)
    assert len(tau) == len(tau0) and np.allclose(poses, poses0, atol=1e-9)
    for smooth in (False, True):
        tau2, poses2 = resample_poses(t + 12.6, P, 0.035, speed=0.5, smooth=smooth)
        assert tau2[-1] == pytest.approx(7.0) and np.allclose(poses2[-1], P[-1], atol=1e-3)
