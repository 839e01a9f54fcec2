"""Replay of a noisy rotating path in MuJoCo: the tracked orientation against the recorded one
and against the noise-free motion the noise was added to."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from psvs_sim.geometry import make_pose, rotation_angle
from psvs_sim.pathfile import TaughtPath
from psvs_sim.teach.replay import run_replay
from psvs_sim.teach.replay_plan import plan_replay, tool_frames

NOISE_DEG = 0.4  # rms rotation angle of the recorded noise (rendered images' orientation noise)


def _rotating_path(T_goal, n=60, dt=0.07, amp=0.1, length=0.03, seed=0):
    """The TOB turned by ``amp`` about a tilted axis through its origin while moved ``length``
    along base x (cosine profiles, at rest at both ends); recorded with rotation noise."""
    t = np.arange(n) * dt
    w = 0.5 * (1 - np.cos(np.pi * t / t[-1]))
    turn = Rotation.from_rotvec(np.outer(amp * w, np.array([1.0, 2.0, 2.0]) / 3.0)).as_matrix()
    true = np.array([make_pose(T_goal[:3, :3] @ R, T_goal[:3, 3] + [length * wi, 0.0, 0.0]) for R, wi in zip(turn, w)])
    noise = Rotation.from_rotvec(np.random.default_rng(seed).normal(0.0, np.radians(NOISE_DEG) / np.sqrt(3), (n, 3)))
    noisy = true.copy()
    noisy[:, :3, :3] = true[:, :3, :3] @ noise.as_matrix()
    return TaughtPath.from_poses(t, noisy, dt), true


def test_noisy_rotating_path_is_tracked_to_the_motion_not_the_noise(kin, goal):
    from psvs_sim.sim.world import build_world

    q, T_fc, T_goal = goal
    taught, true = _rotating_path(T_goal)
    plan = plan_replay(taught, kin, *tool_frames("taught", T_fc), q)
    res = run_replay(plan, build_world(), kin)
    s = res.summary
    rec = taught.poses()
    # Independent of the summary: the tracked tool at the recorded times against the file's
    # poses and against the noise-free motion.
    ang_rec = np.degrees([rotation_angle(a[:3, :3].T @ b[:3, :3]) for a, b in zip(res.tracked_at_recorded, rec)])
    ang_true = np.degrees([rotation_angle(a[:3, :3].T @ b[:3, :3]) for a, b in zip(res.tracked_at_recorded, true)])
    noise = np.degrees([rotation_angle(a[:3, :3].T @ b[:3, :3]) for a, b in zip(rec, true)])
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))
    # The summary's figures are these errors.
    assert s["rms_orientation_error_deg"] == pytest.approx(rms(ang_rec), rel=1e-12)
    assert s["max_orientation_error_deg"] == pytest.approx(ang_rec.max(), rel=1e-12)
    # The arm follows the motion, not the noise: 0.139 deg rms from the noise-free motion
    # (0.114-0.139 over seeds 0-3; what the smoothing of 60 noisy samples leaves) against the
    # recorded noise's 0.39 deg.
    assert rms(ang_true) < 0.2
    # So the error against the recording is the noise, to within that residual (the triangle
    # inequality of the rms of small rotations: a first-order bound).
    assert abs(rms(ang_rec) - rms(noise)) <= rms(ang_true)
    # The position is tracked as on a straight path: 0.016 / 0.023 mm rms / max measured.
    assert s["rms_error_mm"] < 0.05 and s["max_error_mm"] < 0.07
