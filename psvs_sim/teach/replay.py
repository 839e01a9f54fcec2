"""The replay run: a tool frame on the arm follows a planned taught path in real time.

Every cycle a Ruckig position-interface target (the next sample's joint position, velocity
and acceleration) with ``minimum_duration`` = one cycle; the jerk-limited trajectory between
the two states is sampled at every physics step and fed to the position actuators of the
MuJoCo arm, with an inverse-dynamics feed-forward through the servo gains
(:class:`psvs_sim.teach.streamer.PositionStreamer`). The cycle runs in CONTROL's
:class:`psvs_sim.sim.loop.ServoLoop`, built without a camera and with the position streamer
as its reference generator. The plan comes from :mod:`psvs_sim.teach.replay_plan`, the files
and Fig. 17 from :mod:`psvs_sim.teach.replay_report`.

Accuracy is measured where the paper measures it: the tool's tracked pose (from the
simulated joint angles) at each recorded sample's replay time against the recorded pose.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from psvs_sim.geometry import pose_errors
from psvs_sim.progress import Progress
from psvs_sim.sim.loop import ServoLoop, Timing
from psvs_sim.teach.replay_plan import ReplayPlan
from psvs_sim.teach.streamer import PositionStreamer


@dataclass
class ReplayResult:
    plan: ReplayPlan
    tracked_tool: np.ndarray  # (M, 4, 4) tool pose at each replay cycle
    tracked_at_recorded: np.ndarray  # (N, 4, 4) tool pose at each recorded sample's replay time
    summary: dict


def pose_errors_mm_deg(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`psvs_sim.geometry.pose_errors` in mm and degrees."""
    pos, ang = pose_errors(A, B)
    return pos * 1000.0, np.degrees(ang)


def run_replay(plan: ReplayPlan, world, kin, settle_s: float = 0.5, feedforward: bool = True,
               progress: bool = False) -> ReplayResult:
    """Drive the simulated arm along ``plan`` (see the module docstring); returns the tracked path and figures."""
    timing = Timing(physics_dt=float(world.model.opt.timestep), control_dt=plan.cycle_s)
    streamer = PositionStreamer(world, kin.limits, plan.cycle_s, timing.physics_dt, feedforward=feedforward)
    # no camera during replay; the loop streams positions instead of limiting velocities
    loop = ServoLoop(world, kin.limits, None, np.random.default_rng(0), timing=timing, limiter=streamer)
    lead_q, lead_qd, lead_qdd = plan.lead
    L = len(lead_q)
    q_all = np.concatenate([lead_q, plan.q])
    qd_all = np.concatenate([lead_qd, plan.qd])
    qdd_all = np.concatenate([lead_qdd, plan.qdd])
    n_settle = int(np.ceil(settle_s / plan.cycle_s))
    M = len(plan.tau_s)
    # At the end the arm is taken to rest at the last sample.
    q_all = np.concatenate([q_all, np.repeat(plan.q[-1:], n_settle, axis=0)])
    qd_all = np.concatenate([qd_all, np.zeros((n_settle, world.n_joints))])
    qdd_all = np.concatenate([qdd_all, np.zeros((n_settle, world.n_joints))])
    loop.reset(q_all[0], world.T_world_tob, 0)
    tracked = np.empty((M, 4, 4))
    if L == 0:
        tracked[0] = kin.forward(world.q, "flange") @ plan.T_flange_tool
    wall0 = time.perf_counter()
    total = len(q_all)
    with Progress("replay", total - 1, unit="cycles", enabled=progress) as bar:
        for k in range(1, total):
            streamer.set_target(q_all[k], qd_all[k], qdd_all[k])
            loop.run_cycle()
            if 0 <= k - L < M:
                tracked[k - L] = kin.forward(world.q, "flange") @ plan.T_flange_tool
            bar.update(text=f"t = {loop.time:.2f} s")
    wall = time.perf_counter() - wall0
    streamer.sim_q.append(world.q.copy())
    sim_q = np.asarray(streamer.sim_q)  # state at every physics instant, index j <-> t = j * dt
    # Tracked pose at the recorded samples' replay times (linear between physics instants);
    # the path's tau = 0 is the end of the run-up.
    x = (plan.recorded_tau_s + L * plan.cycle_s) / timing.physics_dt
    j0 = np.clip(np.floor(x).astype(int), 0, len(sim_q) - 2)
    w = (x - j0)[:, None]
    q_rec = (1 - w) * sim_q[j0] + w * sim_q[j0 + 1]
    at_rec = np.array([kin.forward(q, "flange") for q in q_rec]) @ plan.T_flange_tool
    pos, ang = pose_errors_mm_deg(at_rec, plan.recorded_tool)
    pos_ref, ang_ref = pose_errors_mm_deg(tracked, plan.tool_targets)
    sim_time = loop.time
    summary = {
        "samples": int(len(plan.recorded_tau_s)),
        "replay_samples": int(M),
        "record_cycle_s": None,  # filled by the caller from the path file
        "replay_cycle_s": plan.cycle_s,
        "speed_factor": plan.speed,
        "duration_s": float(plan.tau_s[-1]),
        "rms_error_mm": float(np.sqrt(np.mean(pos**2))),
        "max_error_mm": float(pos.max()),
        "rms_orientation_error_deg": float(np.sqrt(np.mean(ang**2))),
        "max_orientation_error_deg": float(ang.max()),
        "reference_rms_error_mm": float(np.sqrt(np.mean(pos_ref**2))),
        "reference_max_error_mm": float(pos_ref.max()),
        "peak_velocity_ratio": float(loop.peak_velocity_ratio),
        "peak_acceleration_ratio": float(loop.peak_acceleration_ratio),
        "reference_peak_velocity_ratio": streamer.peak_reference["velocity"],
        "reference_peak_acceleration_ratio": streamer.peak_reference["acceleration"],
        "reference_peak_jerk_ratio": streamer.peak_reference["jerk"],
        "planned_peak_ratios": dict(plan.ratios),
        "cycles": int(loop.cycle),
        "simulated_time_s": float(sim_time),
        "wall_time_s": float(wall),
        "realtime_factor": float(sim_time / wall) if wall > 0 else None,
        "feedforward": bool(feedforward),
    }
    return ReplayResult(plan, tracked, at_rec, summary)
