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


def _errors_mm_deg(A, B):
    """Position (mm) and rotation (deg) errors of pose stacks, from the translation difference and
    from |R_A - R_B|_F = 2 sqrt(2) sin(theta / 2) (a second statement of geometry.pose_errors,
    exact for the micro-degree angles here, where the trace's arccos is not)."""
    pos = np.sqrt(((A[:, :3, 3] - B[:, :3, 3]) ** 2).sum(axis=1)) * 1000.0
    chord = np.sqrt(((A[:, :3, :3] - B[:, :3, :3]) ** 2).sum(axis=(1, 2)))
    return pos, np.degrees(2.0 * np.arcsin(chord / (2.0 * np.sqrt(2.0))))


def test_replay_figures_and_tracked_poses_against_a_recomputation(kin, goal, capsys):
    """Two measurements of one run that must agree: the tool pose sampled at the end of each
    replay cycle (from the arm's joints then) and the one interpolated at each recorded
    sample's time from the joints at every physics step. At speed 1 a recorded sample every
    70 ms falls on every 2.5th replay cycle of 28 ms: recorded sample 2m is replay sample 5m.
    The summary's figures are recomputed from the poses it reports, its counts from the plan."""
    from psvs_sim.sim.world import build_world

    q, T_fc, T_goal = goal
    plan = plan_replay(_line_path(T_goal), kin, *tool_frames("taught", T_fc), q)
    res = run_replay(plan, build_world(), kin)
    assert capsys.readouterr().err == ""  # progress is off unless asked for
    at_rec, tracked = res.tracked_at_recorded, res.tracked_tool
    n = min(len(at_rec[::2]), len(tracked[::5]))
    np.testing.assert_allclose(at_rec[::2][:n], tracked[::5][:n], rtol=0, atol=1e-12)
    s = res.summary
    pos, ang = _errors_mm_deg(at_rec, plan.recorded_tool)
    pos_ref, ang_ref = _errors_mm_deg(tracked, plan.tool_targets)
    for key, value in [("rms_error_mm", np.sqrt(np.mean(pos**2))), ("max_error_mm", pos.max()),
                       ("rms_orientation_error_deg", np.sqrt(np.mean(ang**2))), ("max_orientation_error_deg", ang.max()),
                       ("reference_rms_error_mm", np.sqrt(np.mean(pos_ref**2))), ("reference_max_error_mm", pos_ref.max())]:
        assert s[key] == pytest.approx(value, rel=1e-9, abs=0), key
    assert s["reference_rms_error_mm"] > 0 and s["rms_error_mm"] > 0  # nonzero: the figures can tell errors apart
    lead = len(plan.lead[0])
    settle = int(np.ceil(0.5 / plan.cycle_s))  # the default settle_s
    assert s["cycles"] == lead + len(plan.q) + settle - 1
    assert s["simulated_time_s"] == pytest.approx(s["cycles"] * plan.cycle_s, abs=1e-9)
    assert s["duration_s"] == plan.tau_s[-1] == (len(plan.tau_s) - 1) * plan.cycle_s
    assert s["realtime_factor"] == pytest.approx(s["simulated_time_s"] / s["wall_time_s"])
    assert s["replay_cycle_s"] == 0.028 and s["speed_factor"] == 1.0 and s["feedforward"] is True
    assert s["planned_peak_ratios"] == plan.ratios
    # asked for, the progress bar counts every cycle of the run
    run_replay(plan, build_world(), kin, progress=True)
    assert f"{s['cycles']}/{s['cycles']} cycles" in capsys.readouterr().err


def test_a_plan_without_run_up_and_settling_starts_and_ends_on_its_own_samples(kin, goal):
    """No run-up (the arm placed at the first sample) and no settling: the first tracked pose and
    the first recorded sample's are the first sample's, measured before any cycle (against
    forward kinematics of the reference), and the run ends with the path (no settling cycles).
    The wall time lies within the call's."""
    import dataclasses
    import time

    from psvs_sim.sim.world import build_world

    q, T_fc, T_goal = goal
    plan = plan_replay(_line_path(T_goal), kin, *tool_frames("taught", T_fc), q)
    empty = np.empty((0, kin.nq))
    bare = dataclasses.replace(plan, lead=(empty, empty, empty))
    t0 = time.perf_counter()
    res = run_replay(bare, build_world(), kin, settle_s=0.0)
    outer = time.perf_counter() - t0
    first = kin.forward(plan.q[0], "flange") @ plan.T_flange_tool
    # (2e-7: 5x the 4e-8 measured; the loop's reset settles the arm in MuJoCo; one cycle's
    # travel is 3e-4 m)
    np.testing.assert_allclose(res.tracked_tool[0], first, rtol=0, atol=2e-7)
    np.testing.assert_allclose(res.tracked_at_recorded[0], first, rtol=0, atol=2e-7)
    assert res.summary["cycles"] == len(plan.q) - 1
    assert 0.0 < res.summary["wall_time_s"] <= outer


@pytest.mark.parametrize("lead", [True, False])
def test_the_pose_at_a_recorded_sample_interpolates_the_physics_states_around_its_time(kin, goal, monkeypatch, lead):
    """At speed 0.8 a recorded sample (every 70 ms, replayed every 87.5 ms) falls between
    physics instants (2 ms): its tracked pose is forward kinematics of the arm's joints
    interpolated linearly in time between the two physics states around it (NumPy's interp
    over the states the streamer saw at every instant), from the first sample (at the end of
    the run-up, or at t = 0 without one) to the last (33 samples: 2.8 s, 100 cycles, the run's
    last instant without settling)."""
    import dataclasses

    from psvs_sim.sim.world import build_world
    from psvs_sim.teach import replay

    seen = []

    class Recording(replay.PositionStreamer):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            seen.append(self)

    monkeypatch.setattr(replay, "PositionStreamer", Recording)
    q, T_fc, T_goal = goal
    plan = plan_replay(_line_path(T_goal, n=33), kin, *tool_frames("taught", T_fc), q, speed=0.8)
    if not lead:
        empty = np.empty((0, kin.nq))
        plan = dataclasses.replace(plan, lead=(empty, empty, empty))
    world = build_world()
    res = run_replay(plan, world, kin, settle_s=0.0)
    states = np.asarray(seen[0].sim_q)  # state j at t = j * dt
    dt = float(world.model.opt.timestep)
    t = plan.recorded_tau_s + len(plan.lead[0]) * plan.cycle_s
    frac = t / dt - np.floor(t / dt)
    assert (frac > 0.1).sum() > len(t) // 2  # most samples between two physics instants
    assert t[-1] == pytest.approx((len(states) - 1) * dt)  # the last sample at the last instant
    grid = np.arange(len(states)) * dt
    q_at = np.stack([np.interp(t, grid, states[:, i]) for i in range(kin.nq)], axis=1)
    want = np.array([kin.forward(qi, "flange") for qi in q_at]) @ plan.T_flange_tool
    np.testing.assert_allclose(res.tracked_at_recorded, want, rtol=0, atol=1e-12)
