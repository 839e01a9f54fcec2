"""The replay plan against the planner it replaced, restated here in plain SciPy.

The linear-time planner (banded smoothing splines in psvs_sim.teach.smoothing, the IK chain
of solve_ik_path) solves the same problems as the one before it: SciPy's
``make_smoothing_spline`` with its GCV weight, the least-smoothed joint spline by bisection
of that weight, IK of every replay sample from its neighbour. Its GCV weight is found to
within ``minimize_scalar``'s own tolerance (1e-5 in lam), and that is what the plans differ
by: measured on this path 9.4e-9 m on the tool targets and 9.8e-9 rad on the joint
reference (seeds 4 and 5: up to 3.0e-8 m and 3.5e-8 rad), below the IK's 1e-7 m / 1e-7 rad,
the planner's own tolerance.
"""

import numpy as np
from scipy.interpolate import make_smoothing_spline
from scipy.spatial.transform import Rotation, RotationSpline

from psvs_sim.geometry import make_pose, rot_z, state_to_pose
from psvs_sim.pathfile import TaughtPath
from psvs_sim.robot import solve_ik
from psvs_sim.teach.replay_plan import plan_replay, tool_frames


def _path(T_goal, n=200, dt=0.07, seed=3):
    """A curve with 0.1 mm and 0.1 deg of noise and a 1 mm jump half-way (where a concatenated
    path joins: the joint splines must stiffen there)."""
    t = np.arange(n) * dt
    w = 0.5 * (1 - np.cos(np.pi * t / t[-1]))
    rng = np.random.default_rng(seed)
    jump = np.where(np.arange(n) >= n // 2, 0.001, 0.0)
    poses = np.array([make_pose(T_goal[:3, :3] @ rot_z(0.3 * wi + rng.normal(0, np.radians(0.1))),
                                T_goal[:3, 3] + [0.1 * wi + ji, 0.02 * np.sin(2 * np.pi * wi), 0.0]
                                + rng.normal(0, 1e-4, 3))
                      for wi, ji in zip(w, jump)])
    return TaughtPath.from_poses(t, poses, dt)


def _least(x, y, max_acceleration, max_jerk):
    """The smallest make_smoothing_spline weight within the bounds, bisected in log10 lam."""
    mid = 0.5 * (x[1:] + x[:-1])

    def ok(lam):
        sp = make_smoothing_spline(x, y, lam=lam)
        good = np.max(np.abs(sp(mid, 3))) <= max_jerk
        return (good and (max_acceleration is None or np.max(np.abs(sp(x, 2))) <= max_acceleration)), sp

    lo, hi = -12.0, 6.0
    good, sp = ok(10.0**lo)
    if good:
        return sp
    best = None
    for _ in range(14):
        m = 0.5 * (lo + hi)
        good, cand = ok(10.0**m)
        lo, hi, best = (lo, m, cand) if good else (m, hi, best)
    return best if best is not None else ok(10.0**hi)[1]


def _reference_plan(taught, kin, T_flange_tool, T_tob_tool, q_seed, cycle=0.028):
    P = np.array([state_to_pose(s) for s in taught.states]) @ T_tob_tool
    t = taught.t_s - taught.t_s[0]
    tau = np.arange(int(np.ceil(t[-1] / cycle - 1e-9)) + 1) * cycle
    tq = np.minimum(tau, t[-1])
    pos = np.column_stack([make_smoothing_spline(t, P[:, k, 3])(tq) for k in range(3)])
    quat = Rotation.from_matrix(P[:, :3, :3]).as_quat()
    for i in range(1, len(quat)):
        if quat[i] @ quat[i - 1] < 0:
            quat[i] = -quat[i]
    gcv = np.column_stack([make_smoothing_spline(t, quat[:, k])(t) for k in range(4)])
    stiff = _least(t, quat, None, 0.25 * 0.3)(t)
    quat = stiff if np.sum((stiff - quat) ** 2) > np.sum((gcv - quat) ** 2) else gcv
    R = RotationSpline(t, Rotation.from_quat(quat / np.linalg.norm(quat, axis=1, keepdims=True)))(tq).as_matrix()
    targets = np.array([make_pose(r, p) for r, p in zip(R, pos)])
    q, qs = q_seed, []
    for T in targets @ np.linalg.inv(T_flange_tool):
        q = solve_ik(kin, T, "flange", q0=q, restarts=0, position_tol=1e-7, orientation_tol=1e-7).q
        qs.append(q)
    qs = np.array(qs)
    lim = kin.limits
    splines = [_least(tau, qs[:, j], 0.8 * lim.acceleration[j], 0.8 * lim.jerk[j]) for j in range(kin.nq)]
    return tau, targets, *(np.column_stack([sp(tau, nu) for sp in splines]) for nu in range(4))


def test_the_plan_is_the_scipy_planners_within_its_gcv_tolerance(kin, goal):
    q0, T_fc, T_goal = goal
    taught = _path(T_goal)
    T_ft, T_tt = tool_frames("taught", T_fc)
    plan = plan_replay(taught, kin, T_ft, T_tt, q0)
    tau, targets, q, qd, qdd, qddd = _reference_plan(taught, kin, T_ft, T_tt, q0)
    assert np.array_equal(plan.tau_s, tau)
    # The jump makes the joint references stiffen (the bisection runs): near the jerk bound.
    assert 0.7 < plan.ratios["jerk"] <= 0.8 and np.max(np.abs(qddd) / kin.limits.jerk) <= 0.8
    assert np.max(np.abs(plan.tool_targets - targets)) < 2.5e-8  # measured 9.4e-9 m
    assert np.max(np.abs(plan.q - q)) < 2.5e-8  # measured 9.8e-9 rad
    assert np.max(np.abs(plan.qd - qd)) < 1.2e-7  # measured 4.2e-8 rad/s
    assert np.max(np.abs(plan.qdd - qdd)) < 2e-6  # measured 7.6e-7 rad/s^2


def test_planning_reports_its_steps_and_the_bench_path_is_the_taught_one_repeated(kin, goal, capsys):
    from psvs_sim.benchmarks.teach import concatenated

    q0, T_fc, T_goal = goal
    taught = _path(T_goal)
    thrice = concatenated(taught, 3)
    assert np.allclose(thrice.t_s[200:] - thrice.t_s[:400], 200 * 0.07)
    assert np.array_equal(thrice.states[400:], taught.states) and thrice.record_cycle_s == taught.record_cycle_s
    plan = plan_replay(taught, kin, *tool_frames("taught", T_fc), q0, progress=True)
    # Not a terminal: one bar, a line at the start and one per tenth; 9 smoothing steps, one
    # per 256 IK samples, 6 joints, the deviation check.
    lines = capsys.readouterr().err.splitlines()
    total = 9 + -(-len(plan.tau_s) // 256) + 6 + 1
    assert all(ln.startswith("replay: planning 200 samples [") for ln in lines) and 2 <= len(lines) <= 11
    assert f"] {total}/{total} steps" in lines[-1] and lines[-1].endswith("deviation check")
