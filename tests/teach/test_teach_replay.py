"""Replay: reachability and limits checked before the arm moves; a short path tracked in MuJoCo."""

import numpy as np
import pytest

from psvs_sim.errors import UnreachableError
from psvs_sim.geometry import make_pose
from psvs_sim.pathfile import TaughtPath
from psvs_sim.teach.replay import run_replay
from psvs_sim.teach.replay_plan import lead_in, plan_replay, tool_frames


def _line_path(T_goal, n=60, length=0.04, dt=0.07):
    """The TOB moved along base x by ``length`` with a smooth (cosine) profile, at rest at both ends."""
    t = np.arange(n) * dt
    w = 0.5 * (1 - np.cos(np.pi * t / t[-1]))
    poses = np.array([make_pose(T_goal[:3, :3], T_goal[:3, 3] + [length * wi, 0.0, 0.0]) for wi in w])
    return TaughtPath.from_poses(t, poses, dt)


def test_unreachable_sample_is_named_and_nothing_moves(kin, goal):
    q, T_fc, T_goal = goal
    taught = _line_path(T_goal, n=10)
    states = taught.states.copy()
    # The whole path 3 m away: out of reach, and no outlier (a single sample off is one, refused
    # before any IK: tests/teach/test_teach_hardening.py).
    states[:, 0] += 3000.0
    bad = TaughtPath(taught.t_s, states, 0.07)
    with pytest.raises(UnreachableError, match=r"recorded sample 0 \(t = 0\.000 s\).*arm did not move|arm did not move[\s\S]*recorded sample 0"):
        plan_replay(bad, kin, *tool_frames("taught", T_fc), q)


def test_too_fast_names_the_speed_that_fits(kin, goal):
    q, T_fc, T_goal = goal
    taught = _line_path(T_goal, n=20, length=0.3)  # 300 mm in 1.3 s
    with pytest.raises(UnreachableError, match="speed factor"):
        plan_replay(taught, kin, *tool_frames("taught", T_fc), q, speed=5.0)


def test_lead_in_starts_at_rest_and_arrives_in_the_start_state(kin):
    q0 = np.array([0.1, 0.5, -0.5, 0.0, 0.3, 0.0])
    qd0 = np.array([0.01, -0.02, 0.0, 0.005, 0.0, 0.0])
    q, qd, qdd = lead_in(q0, qd0, np.zeros(6), kin.limits, 0.028)
    assert len(q) > 0 and np.allclose(qd[0], 0.0, atol=1e-9)
    # One cycle before tau = 0 the run-up is one cycle of travel short of q0 (to first order).
    assert np.allclose(q[-1], q0 - qd0 * 0.028, atol=1e-5)
    assert np.allclose(qd[-1], qd0, atol=1e-3)


def test_short_path_is_tracked_within_limits(kin, goal):
    from psvs_sim.sim.world import build_world

    q, T_fc, T_goal = goal
    taught = _line_path(T_goal)
    plan = plan_replay(taught, kin, *tool_frames("taught", T_fc), q)
    assert np.allclose(np.diff(plan.tau_s), 0.028, atol=1e-12)
    res = run_replay(plan, build_world(), kin)
    s = res.summary
    assert s["rms_error_mm"] < 0.1 and s["max_error_mm"] < 0.3
    assert s["peak_velocity_ratio"] <= 1.0 and s["reference_peak_acceleration_ratio"] <= 1.0
    assert s["reference_peak_jerk_ratio"] <= 1.0 + 1e-6
    assert s["samples"] == 60 and s["replay_samples"] == len(plan.tau_s)
