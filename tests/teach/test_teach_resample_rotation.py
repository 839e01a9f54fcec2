"""Replay's orientation smoothing on noisy rotating paths, against the noise-free motion.

The true motion turns about a fixed, tilted axis by ``amp (1 - cos(pi t / T)) / 2`` (peak
rate ``amp pi / 2T``, acceleration ``amp (pi/T)^2 / 2``, jerk ``amp (pi/T)^3 / 2``); the
recorded orientations carry Gaussian rotation noise (0.4 deg rms, the rendered images'
orientation noise that the module docstring names). The peaks of the resampled orientation
are measured by finite differences of the output matrices alone (SciPy's rotations), not
from the package's splines: the third difference of a C2 path sampled at h, divided by
h^3, is a weighted mean of its jerk, so it cannot overstate the peak jerk.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim.geometry import make_pose
from psvs_sim.teach.resample import resample_poses

#: The documented bound on the resampled orientation's angular jerk (rad/s^3, resample_poses).
MAX_ANGULAR_JERK = 0.3
NOISE_DEG = 0.4  # rms rotation angle of the recorded noise
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0


def rotating_path(n, amp, seed, dt=0.07):
    """(t, noisy poses, true poses, (peak rate, acceleration, jerk) of the true motion)."""
    t = np.arange(n) * dt
    T = t[-1]
    w = 0.5 * (1 - np.cos(np.pi * t / T))
    truth = Rotation.from_rotvec(np.outer(amp * w, AXIS))
    rng = np.random.default_rng(seed)
    noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(NOISE_DEG) / np.sqrt(3), (n, 3)))
    pos = np.outer(w, [0.05, 0.02, 0.0])
    noisy = np.array([make_pose(r, p) for r, p in zip((noise * truth).as_matrix(), pos + rng.normal(0, 1e-4, (n, 3)))])
    true = np.array([make_pose(r, p) for r, p in zip(truth.as_matrix(), pos)])
    peaks = (amp * np.pi / (2 * T), amp * (np.pi / T) ** 2 / 2, amp * (np.pi / T) ** 3 / 2)
    return t, noisy, true, peaks


def angular_peaks(poses, dt):
    """Peak |angular rate|, |acceleration|, |jerk| (world frame) of orientations sampled every dt."""
    R = Rotation.from_matrix(poses[:, :3, :3])
    w = R[:-1].apply((R[:-1].inv() * R[1:]).as_rotvec()) / dt
    a = np.diff(w, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    return tuple(float(np.max(np.linalg.norm(x, axis=1))) for x in (w, a, j))


def resampled(t, poses):
    tau, out = resample_poses(t, poses, 0.028, smooth=True)
    # The grid point past the recording repeats the final pose (documented): a step in the
    # rate there that is not part of the smoothed motion.
    return tau, out[tau <= t[-1] - t[0] + 1e-12]


@pytest.mark.parametrize("seed", range(4))
def test_fast_noisy_rotation_keeps_the_documented_jerk_bound(seed):
    # 0.3 rad in 4.1 s: true peak jerk 0.066 rad/s^3, but the noise makes generalised
    # cross-validation's fit rougher than the bound allows (1.55 / 0.40 rad/s^3 on seeds 0 / 1),
    # so the bounded fit must be the one chosen; measured 0.17-0.23 rad/s^3 over seeds 0-3.
    # (Bounding each quaternion component at j/2, as before, gave 0.36-0.50: the norm of four
    # components can be twice the largest.)
    t, noisy, true, (w_true, a_true, _) = rotating_path(60, 0.3, seed)
    _, out = resampled(t, noisy)
    w, a, j = angular_peaks(out, 0.028)
    assert j <= MAX_ANGULAR_JERK
    # The smoothing neither adds rate nor loses it: the true peak rate to within 5 % (measured
    # 0.2-1.8 % over seeds 0-3) and no acceleration beyond the true peak's 1.3x (measured 0.79-0.90x).
    assert w == pytest.approx(w_true, rel=0.05)
    assert a <= 1.3 * a_true


@pytest.mark.parametrize("seed", range(2))
def test_slow_noisy_rotation_is_smoothed_as_the_noise_asks(seed):
    # 0.3 rad in 14 s (true peak acceleration 0.0076 rad/s^2): here cross-validation smooths
    # more than the jerk bound needs, and the smoother fit must win. The fit held at the bound
    # keeps noise whose acceleration is 3.1-4.6x the true peak (seeds 0-7), its rate 6-11 % high.
    t, noisy, true, (w_true, a_true, _) = rotating_path(200, 0.3, seed)
    _, out = resampled(t, noisy)
    w, a, j = angular_peaks(out, 0.028)
    assert j <= MAX_ANGULAR_JERK
    assert w == pytest.approx(w_true, rel=0.1)  # measured 1.1 / 5.6 % (seeds 0 / 1)
    # Measured 1.13 / 1.75x the true peak acceleration (seeds 0 / 1; up to 1.85x over seeds 0-7).
    assert a <= 2.5 * a_true


def _quaternions(angles):
    """SciPy's quaternions of the matrices of rotations by ``angles`` about AXIS (as resample_poses gets them)."""
    return Rotation.from_matrix(Rotation.from_rotvec(np.outer(angles, AXIS)).as_matrix()).as_quat()


def test_quaternion_sign_flip_is_made_continuous():
    # SciPy's quaternion of a matrix changes sign at about 4.33 rad about AXIS (q and -q are
    # one rotation); smoothing the components across that jump would average q with -q. A
    # constant-rate turn whose first two samples straddle the change: the smoothed path must
    # stay on the motion from its first sample on.
    fine = np.linspace(4.0, 4.7, 70001)
    flip = fine[1:][np.sum(_quaternions(fine)[1:] * _quaternions(fine)[:-1], axis=1) < 0]
    assert len(flip) == 1
    rate, n = 0.1, 60
    t = np.arange(n) * 0.07
    start = flip[0] - 0.5 * rate * 0.07
    poses = np.array([make_pose(r, [0.0, 0.0, 0.5]) for r in Rotation.from_rotvec(np.outer(start + rate * t, AXIS)).as_matrix()])
    q = _quaternions(start + rate * t)
    assert q[1] @ q[0] < 0 < np.min(np.sum(q[2:] * q[1:-1], axis=1))  # the premise
    tau, out = resampled(t, poses)
    truth = Rotation.from_rotvec(np.outer(start + rate * tau[: len(out)], AXIS))
    err = (truth.inv() * Rotation.from_matrix(out[:, :3, :3])).magnitude()
    assert np.degrees(err.max()) < 3e-7  # 9e-8 deg measured


@pytest.mark.parametrize("n", [4, 5])
def test_paths_shorter_than_the_smoothing_spline_needs_are_interpolated(n):
    # make_smoothing_spline needs 5 samples: fewer are interpolated (through every sample), 5
    # are smoothed (the noise is not reproduced).
    t, noisy, _, _ = rotating_path(n, 0.3, 0)
    tau, out = resample_poses(t, noisy, 0.035, smooth=True)  # every second grid point is a sample
    dev = (Rotation.from_matrix(out[::2, :3, :3]).inv() * Rotation.from_matrix(noisy[:, :3, :3])).magnitude()
    if n < 5:
        assert np.degrees(dev.max()) < 1e-9
    else:
        assert np.degrees(dev.max()) > 0.05  # the 0.4 deg noise is smoothed away


def test_a_turn_past_half_a_revolution_from_the_first_sample_stays_continuous():
    # 0.2 -> 4.37 rad at 0.5 rad/s: after 3.14 rad from the first orientation the quaternions
    # change hemisphere relative to the first one (q . q0 < 0), while consecutive samples stay
    # 2 deg apart. Signs must follow the previous sample, not the first: a flip against the
    # first would put a 180 deg jump into the smoothed path. Measured 0.11 deg (the natural
    # spline's ends on a constant-rate turn).
    rate, n = 0.5, 120
    t = np.arange(n) * 0.07
    poses = np.array([make_pose(r, [0.0, 0.0, 0.5]) for r in Rotation.from_rotvec(np.outer(0.2 + rate * t, AXIS)).as_matrix()])
    tau, out = resampled(t, poses)
    truth = Rotation.from_rotvec(np.outer(0.2 + rate * tau[: len(out)], AXIS))
    err = (truth.inv() * Rotation.from_matrix(out[:, :3, :3])).magnitude()
    assert np.degrees(err.max()) < 0.5


@pytest.mark.parametrize("seed", range(2))
def test_smoothed_positions_are_closer_to_the_motion_than_the_noisy_samples(seed):
    # The positions' 0.1 mm noise per axis: the smoothing spline at the samples' own times is
    # nearer the true motion (measured rms 0.040 / 0.038 mm against 0.105 / 0.094 mm).
    t, noisy, true, _ = rotating_path(60, 0.3, seed)
    _, _, at = resample_poses(t, noisy, 0.028, smooth=True, at_samples=True)
    rms = np.sqrt(np.mean((at[:, :3, 3] - true[:, :3, 3]) ** 2))
    assert rms < 0.6 * np.sqrt(np.mean((noisy[:, :3, 3] - true[:, :3, 3]) ** 2))
    assert np.abs(at[:, :3, 3] - true[:, :3, 3]).max() < 5e-4
