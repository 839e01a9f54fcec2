"""Replay of a taught path: a tool frame on the arm follows the recorded poses in real time.

Pipeline (all of it before the arm moves, then the run):

1. **Tool**: the tool frame on the flange, ``T_flange_tool``, and where it must be relative to
   each recorded TOB pose, ``T_tob_tool``. ``taught`` (default) is the servo goal point:
   ``T_flange_tool = T_flange_cam @ T_cam_tob*`` (d_des along the camera axis) and
   ``T_tob_tool = I``, so the arm repeats the taught motion. ``pin`` is the welding-style
   option: a straight tool of ``tool_length_m`` along flange +z whose tip follows the TOB's
   pin tip (``T_tob_tool`` = the pin offset), torch axis along the pin.
2. **Resampling** to the replay cycle with smoothing (:func:`psvs_sim.teach.resample.resample_poses`,
   speed factor): the recorded tremor and sensor noise have jerks no arm has.
3. **Inverse kinematics** of every replay sample, each warm-started from the previous solution
   (Pinocchio, :func:`psvs_sim.robot.solve_ik`). A sample without a solution, or a joint jump
   between neighbours (a change of arm configuration), makes the whole path unreachable:
   :class:`~psvs_sim.errors.UnreachableError` lists the offending recorded samples (IK of the
   recorded samples themselves) or replay samples, and the arm never moves.
4. **Joint reference**: each joint's IK samples through the least-smoothed cubic smoothing
   spline within 80 % of its acceleration and jerk limits (:func:`joint_reference`). A path
   faster than 80 % of a velocity limit, or one whose smoothing moves the tool more than
   ``max_deviation_m`` (2 mm) off the path, is refused the same way (the message says which
   speed factor fits, or to slow down). A run-up from rest (:func:`lead_in`) reaches the
   path's first state at tau = 0.
5. **Run**: every cycle a Ruckig position-interface target (the next sample's joint position,
   velocity and acceleration) with ``minimum_duration`` = one cycle; the jerk-limited
   trajectory between the two states is sampled at every physics step and fed to the
   position actuators of the MuJoCo arm, with an inverse-dynamics feed-forward through the
   servo gains (:class:`PositionStreamer`). The cycle runs in CONTROL's
   :class:`psvs_sim.sim.loop.ServoLoop`, built without a camera and with the position
   streamer as its reference generator.

Accuracy is measured where the paper measures it: the tool's tracked pose (from the
simulated joint angles) at each recorded sample's replay time against the recorded pose.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from psvs_sim.errors import ConfigError, UnreachableError
from psvs_sim.geometry import invert_pose, make_pose, pose_to_state, rotation_angle
from psvs_sim.pathfile import TaughtPath
from psvs_sim.teach.resample import least_smoothing_spline, resample_poses
from psvs_sim.validation import positive

TOOLS = ("taught", "pin")
#: Largest joint step (rad) between neighbouring IK samples accepted as the same arm configuration.
MAX_JOINT_STEP_RAD = 0.5
#: The joint reference keeps within this fraction of the velocity, acceleration and jerk limits.
LIMIT_MARGIN = 0.8
#: A recorded sample farther than this from the smoothed path (position, orientation of the
#: tool) is an outlier the replay would smooth away unseen: the path is refused, naming it.
#: Measured (``psvs-sim teach``, default noise, seed 0; trapezium and circle on the fast path,
#: trapezium on rendered images; both tools): at most 0.60 mm and 0.17 deg.
MAX_SAMPLE_DEVIATION_M = 0.005
MAX_SAMPLE_DEVIATION_DEG = 3.0


def joint_reference(tau, q, a_max: float, j_max: float, margin: float = LIMIT_MARGIN):
    """The least-smoothed cubic smoothing spline of one joint's IK samples within ``margin`` of its limits.

    The samples come from noisy measurements whose jerk no arm has; the motion itself is
    slow. See :func:`psvs_sim.teach.resample.least_smoothing_spline`.
    """
    return least_smoothing_spline(tau, q, margin * a_max, margin * j_max)


def tool_frames(tool: str, T_flange_cam, d_des_m: float = 0.55, pin_length_m: float = 0.060,
                tool_length_m: float = 0.40) -> tuple[np.ndarray, np.ndarray]:
    """``(T_flange_tool, T_tob_tool)`` of a replay tool (see the module docstring)."""
    if tool == "taught":
        return np.asarray(T_flange_cam, dtype=float) @ make_pose(t=[0.0, 0.0, d_des_m]), np.eye(4)
    if tool == "pin":
        return make_pose(t=[0.0, 0.0, positive(tool_length_m, "tool_length_m")]), make_pose(t=[0.0, 0.0, pin_length_m])
    raise ConfigError(f"tool must be one of {list(TOOLS)}, got {tool!r}")


@dataclass
class ReplayPlan:
    """Everything the run needs, computed and checked before the arm moves."""

    tau_s: np.ndarray  # (M,) replay times, exact multiples of cycle_s
    tool_targets: np.ndarray  # (M, 4, 4) tool poses to follow
    q: np.ndarray  # (M, n) joint reference at tau
    qd: np.ndarray
    qdd: np.ndarray
    cycle_s: float
    speed: float
    T_flange_tool: np.ndarray
    recorded_tau_s: np.ndarray  # (N,) replay time of each recorded sample
    recorded_tool: np.ndarray  # (N, 4, 4) recorded tool poses
    ratios: dict = field(default_factory=dict)  # peak |reference| / limit
    lead: tuple = ()  # (q, qd, qdd) of the run-up before tau = 0 (see lead_in)


def _ik_chain(kin, targets, q_seed, what: str, times, progress: bool = False) -> tuple[np.ndarray, list[str]]:
    """Warm-started IK along a sequence of flange targets; returns (q (N, n), problems)."""
    from psvs_sim.robot import solve_ik

    qs = np.empty((len(targets), kin.nq))
    problems: list[str] = []
    q = np.asarray(q_seed, dtype=float)
    for i, T in enumerate(targets):
        r = solve_ik(kin, T, "flange", q0=q, restarts=0, position_tol=1e-7, orientation_tol=1e-7)
        if not r.success:
            problems.append(f"{what} {i} (t = {times[i]:.3f} s): no inverse kinematics solution "
                            f"(residual {r.position_error_m * 1000:.2f} mm, {np.degrees(r.orientation_error_rad):.2f} deg)")
        elif np.max(np.abs(r.q - q)) > MAX_JOINT_STEP_RAD and i > 0:
            j = int(np.argmax(np.abs(r.q - q)))
            problems.append(f"{what} {i} (t = {times[i]:.3f} s): joint {j + 1} would jump by "
                            f"{np.degrees(r.q[j] - q[j]):.1f} deg (the arm would change configuration)")
        qs[i] = r.q
        q = r.q
        if progress and i % 2000 == 1999:
            print(f"replay: inverse kinematics of {what}s, {i + 1} of {len(targets)}", file=sys.stderr)
    return qs, problems


def _check_outliers(t_s, recorded_tool, cycle_s: float, speed: float, most: int = 10):
    """The smoothed, resampled path ``(tau, tool poses)``, after checking that every recorded
    sample lies on it (within :data:`MAX_SAMPLE_DEVIATION_M` and ``_DEG``).

    An outlier (a misread pose, an edited file) would be smoothed away unseen, and it drags
    the smoothing of its neighbours with it; so the worst sample beyond the limits is set
    aside and the rest smoothed again, up to ``most`` times, and the ones set aside are
    refused by name before any IK.
    """
    keep = np.ones(len(t_s), dtype=bool)
    outliers: list[str] = []
    while True:
        tau, grid, smoothed = resample_poses(t_s[keep], recorded_tool[keep], cycle_s, speed, smooth=True, at_samples=True)
        rec = recorded_tool[keep]
        pos = np.linalg.norm(rec[:, :3, 3] - smoothed[:, :3, 3], axis=1)
        ang = np.degrees([rotation_angle(a[:3, :3].T @ b[:3, :3]) for a, b in zip(rec, smoothed)])
        score = np.maximum(pos / MAX_SAMPLE_DEVIATION_M, ang / MAX_SAMPLE_DEVIATION_DEG)
        j = int(np.argmax(score))
        if score[j] <= 1.0 or len(outliers) == most or keep.sum() <= 2:
            break
        i = int(np.flatnonzero(keep)[j])
        outliers.append(f"samples[{i}] (t = {t_s[i]:.3f} s): {pos[j] * 1000:.1f} mm and {ang[j]:.1f} deg "
                        f"off the smoothed path")
        keep[i] = False
    if outliers:
        more = " (the first ones found; there are more)" if score[j] > 1.0 else ""
        raise UnreachableError(
            f"{len(outliers)} of {len(t_s)} recorded samples are outliers{more}: farther than "
            f"{MAX_SAMPLE_DEVIATION_M * 1000:g} mm or {MAX_SAMPLE_DEVIATION_DEG:g} deg from the smoothed path, which "
            f"would pass them by; the arm did not move (correct or remove them):\n  " + "\n  ".join(outliers))
    return tau, grid


def _raise_problems(problems: list[str], n_total: int, what: str) -> None:
    shown = "\n  ".join(problems[:10])
    more = f"\n  ... and {len(problems) - 10} more" if len(problems) > 10 else ""
    raise UnreachableError(f"{len(problems)} of {n_total} {what} cannot be followed; the arm did not move:\n  {shown}{more}")


def plan_replay(taught: TaughtPath, kin, T_flange_tool, T_tob_tool, q_seed, cycle_s: float = 0.028,
                speed: float = 1.0, max_deviation_m: float = 0.002, progress: bool = False) -> ReplayPlan:
    """Resample, solve IK and check reachability and joint limits of the whole path (see module docstring)."""
    from scipy.interpolate import CubicSpline

    cycle_s = positive(cycle_s, "replay cycle_s")
    speed = positive(speed, "speed factor")
    T_tool_flange = invert_pose(T_flange_tool)
    recorded_tool = taught.poses() @ T_tob_tool
    tau, tool_targets = _check_outliers(taught.t_s, recorded_tool, cycle_s, speed)
    q, problems = _ik_chain(kin, tool_targets @ T_tool_flange, q_seed, "replay sample", tau, progress)
    if problems:
        # Name the recorded samples a user can look up in the file, when they are the cause.
        _, rec_problems = _ik_chain(kin, recorded_tool @ T_tool_flange, q_seed, "recorded sample", taught.t_s)
        if rec_problems:
            _raise_problems(rec_problems, len(taught), "recorded samples")
        _raise_problems(problems, len(tau), "replay samples")
    lim = kin.limits
    raw_qd = CubicSpline(tau, q)(tau, 1)
    ratio_v = float(np.max(np.abs(raw_qd) / lim.velocity))
    if ratio_v > LIMIT_MARGIN:
        k, j = np.unravel_index(int(np.argmax(np.abs(raw_qd) / lim.velocity)), raw_qd.shape)
        raise UnreachableError(
            f"replay at speed factor {speed:g} needs joint {j + 1} at {ratio_v:.2f} times its velocity limit "
            f"at t = {tau[k]:.3f} s; the arm did not move (a speed factor of at most {speed * LIMIT_MARGIN / ratio_v:.3g} fits)"
        )
    splines = [joint_reference(tau, q[:, j], lim.acceleration[j], lim.jerk[j]) for j in range(kin.nq)]
    q_ref = np.column_stack([sp(tau) for sp in splines])
    qd, qdd, qddd = (np.column_stack([sp(tau, nu) for sp in splines]) for nu in (1, 2, 3))
    ratios = {
        "velocity": float(np.max(np.abs(qd) / lim.velocity)),
        "acceleration": float(np.max(np.abs(qdd) / lim.acceleration)),
        "jerk": float(np.max(np.abs(qddd) / lim.jerk)),
    }
    # The smoothing keeps within LIMIT_MARGIN; a path too short to smooth (fewer than
    # MIN_SMOOTHING_SAMPLES replay samples) is interpolated and must fit the limits as it is.
    over = {k: v for k, v in ratios.items() if v > 1.0 + 1e-9}
    if over:
        k, v = max(over.items(), key=lambda kv: kv[1])
        raise UnreachableError(
            f"at speed factor {speed:g} the path ({len(taught)} samples, {tau[-1]:.3f} s of replay) needs "
            f"{v:.2f} times the joints' {k} limit; the arm did not move (try a smaller --speed or a longer path)"
        )
    # What the smoothing costs at the tool: too much means the path is too fast for the arm.
    smoothed_tool = np.array([kin.forward(qq, "flange") for qq in q_ref]) @ T_flange_tool
    dev = np.linalg.norm(smoothed_tool[:, :3, 3] - tool_targets[:, :3, 3], axis=1)
    ratios["smoothing_max_deviation_mm"] = float(dev.max() * 1000.0)
    if dev.max() > max_deviation_m:
        k = int(np.argmax(dev))
        raise UnreachableError(
            f"at speed factor {speed:g} the path needs more joint acceleration or jerk than the limits allow: "
            f"keeping within them would move the tool {dev[k] * 1000:.2f} mm off the path at t = {tau[k]:.3f} s "
            f"(allowed {max_deviation_m * 1000:.2f} mm); the arm did not move (try a smaller --speed)"
        )
    q = q_ref
    lead = lead_in(q[0], qd[0], qdd[0], kin.limits, cycle_s)
    return ReplayPlan(tau, tool_targets, q, qd, qdd, cycle_s, speed, np.asarray(T_flange_tool, dtype=float),
                      (taught.t_s - taught.t_s[0]) / speed, recorded_tool, ratios, lead)


def lead_in(q0, qd0, qdd0, limits, cycle_s: float, scale: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A jerk-limited run-up from rest that arrives at the path's first state (q0, qd0, qdd0) at tau = 0.

    The recorded path starts moving (a hand is never still), the arm starts at rest. Ruckig's
    velocity interface brakes the time-reversed start state ``(q0, -qd0, qdd0)`` to rest
    within ``scale`` times the limits; played backwards that is a run-up ending exactly in
    the start state. Returned on the replay grid tau = -K cycle_s .. -cycle_s: (q, qd, qdd),
    each (K, n), first row at rest; K = 0 when the path starts at rest.
    """
    from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

    n = len(q0)
    if np.all(np.abs(qd0) < 1e-12) and np.all(np.abs(qdd0) < 1e-12):
        return np.empty((0, n)), np.empty((0, n)), np.empty((0, n))
    inp = InputParameter(n)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(q0), list(-qd0), list(qdd0)
    inp.target_velocity, inp.target_acceleration = [0.0] * n, [0.0] * n
    inp.max_velocity = list(np.asarray(limits.velocity) * scale)
    inp.max_acceleration = list(np.maximum(np.asarray(limits.acceleration) * scale, np.abs(qdd0) * 1.001))
    inp.max_jerk = list(np.asarray(limits.jerk) * scale)
    traj = Trajectory(n)
    if Ruckig(n).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise UnreachableError("no jerk-limited run-up from rest reaches the path's start state")
    S = traj.duration
    K = int(np.ceil(S / cycle_s - 1e-9))
    rows = [traj.at_time(min(S, (k + 1) * cycle_s)) for k in reversed(range(K))]  # tau = -(k+1) cycle_s
    q = np.array([r[0] for r in rows])
    qd = -np.array([r[1] for r in rows])
    qdd = np.array([r[2] for r in rows])
    return q, qd, qdd


class PositionStreamer:
    """Ruckig position-interface streaming, a drop-in for the loop's velocity limiter.

    :meth:`set_target` (once per cycle) computes the jerk-limited trajectory from the current
    reference state to the target state (position, velocity, acceleration) with
    ``minimum_duration = cycle_s``: when the target is within the limits the reference reaches
    it exactly at the end of the cycle, otherwise later (the limits always win). Ruckig's
    waypoints (``intermediate_positions``) are never used. :meth:`step` (every physics step)
    advances along that trajectory and returns the actuator command.

    Feed-forward: a position actuator applies ``gain * ctrl + b0 + b1 q + b2 qd``; the command
    is the ``ctrl`` for which that force equals the inverse dynamics of the reference
    (``mj_inverse`` at the reference position, velocity and acceleration: inertia, armature,
    Coriolis, joint damping), evaluated at the reference state, so the servo's own stiffness only has
    to correct deviations. With ``feedforward=False`` the command is the reference position.
    """

    def __init__(self, world, limits, cycle_s: float, physics_dt: float, scale: float = 0.95,
                 feedforward: bool = True):
        from ruckig import InputParameter, Ruckig, Trajectory

        self.world = world
        self.n = world.n_joints
        self.cycle_s, self.dt = cycle_s, physics_dt
        self.v_lim = np.asarray(limits.velocity, dtype=float)
        self.a_lim = np.asarray(limits.acceleration, dtype=float)
        self.j_max = np.asarray(limits.jerk, dtype=float)
        self.v_max, self.a_max = self.v_lim * scale, self.a_lim * scale
        self.lower, self.upper = np.asarray(limits.lower, dtype=float), np.asarray(limits.upper, dtype=float)
        self._otg = Ruckig(self.n)
        self._inp = InputParameter(self.n)
        self._traj = Trajectory(self.n)
        self._inp.max_velocity = self.v_max.tolist()
        self._inp.max_acceleration = self.a_max.tolist()
        self._inp.max_jerk = self.j_max.tolist()
        self._inp.minimum_duration = cycle_s
        self.feedforward = feedforward
        # Actuator i drives arm joint i (the loop writes the command straight into ctrl).
        self._gain = world.model.actuator_gainprm[:, 0].copy()
        self._bias = world.model.actuator_biasprm[:, :3].copy()
        self._ff_data = mujoco.MjData(world.model)
        self.peak_reference = {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0}
        self.sim_q: list[np.ndarray] = []

    def reset(self, q) -> None:
        self.q = np.asarray(q, dtype=float).copy()
        self.qd = np.zeros(self.n)
        self.qdd = np.zeros(self.n)
        self._t = 0.0
        self._have_traj = False
        self.peak_reference = {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0}
        self.sim_q = []

    def set_target(self, q, qd, qdd) -> None:
        from ruckig import Result

        inp = self._inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = self.q.tolist(), self.qd.tolist(), self.qdd.tolist()
        inp.target_position = np.clip(q, self.lower, self.upper).tolist()
        inp.target_velocity = np.clip(qd, -self.v_max, self.v_max).tolist()
        inp.target_acceleration = np.clip(qdd, -self.a_max, self.a_max).tolist()
        res = self._otg.calculate(inp, self._traj)
        if res not in (Result.Working, Result.Finished):
            raise RuntimeError(f"Ruckig failed ({res}) from q={self.q}, qd={self.qd}, qdd={self.qdd}")
        self._t = 0.0
        self._have_traj = True

    def step(self) -> np.ndarray:
        self.sim_q.append(self.world.q.copy())  # the arm's state at this physics instant
        if self._have_traj:
            self._t += self.dt
            p, v, a = (np.asarray(x) for x in self._traj.at_time(self._t))
            jerk = np.max(np.abs(a - self.qdd) / (self.dt * self.j_max))
            self.q, self.qd, self.qdd = np.clip(p, self.lower, self.upper), v, a
            pk = self.peak_reference
            pk["velocity"] = max(pk["velocity"], float(np.max(np.abs(v) / self.v_lim)))
            pk["acceleration"] = max(pk["acceleration"], float(np.max(np.abs(a) / self.a_lim)))
            pk["jerk"] = max(pk["jerk"], float(jerk))
        return self._command()

    def _command(self) -> np.ndarray:
        if not self.feedforward:
            return self.q.copy()
        d, m = self._ff_data, self.world.model
        d.qpos[self.world.qpos_adr] = self.q
        d.qvel[self.world.dof_adr] = self.qd
        d.qacc[self.world.dof_adr] = self.qdd
        mujoco.mj_inverse(m, d)
        force = d.qfrc_inverse[self.world.dof_adr]
        b = self._bias
        return (force - b[:, 0] - b[:, 1] * self.q - b[:, 2] * self.qd) / self._gain


@dataclass
class ReplayResult:
    plan: ReplayPlan
    tracked_tool: np.ndarray  # (M, 4, 4) tool pose at each replay cycle
    tracked_at_recorded: np.ndarray  # (N, 4, 4) tool pose at each recorded sample's replay time
    summary: dict


def _pose_errors(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pose: position error (mm) and orientation error (deg) between two (N, 4, 4) stacks."""
    pos = np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1) * 1000.0
    ang = np.degrees([rotation_angle(a[:3, :3].T @ b[:3, :3]) for a, b in zip(A, B)])
    return pos, np.asarray(ang)


def run_replay(plan: ReplayPlan, world, kin, settle_s: float = 0.5, feedforward: bool = True,
               progress: bool = False) -> ReplayResult:
    """Drive the simulated arm along ``plan`` (see the module docstring); returns the tracked path and figures."""
    from psvs_sim.sim.loop import ServoLoop, Timing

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
    for k in range(1, total):
        streamer.set_target(q_all[k], qd_all[k], qdd_all[k])
        loop.run_cycle()
        if 0 <= k - L < M:
            tracked[k - L] = kin.forward(world.q, "flange") @ plan.T_flange_tool
        if progress and k % 200 == 0:
            print(f"replay: cycle {k}/{total - 1}, t = {loop.time:.2f} s", file=sys.stderr)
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
    pos, ang = _pose_errors(at_rec, plan.recorded_tool)
    pos_ref, ang_ref = _pose_errors(tracked, plan.tool_targets)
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


REPLAY_SCHEMA = "psvs_sim.replay_summary"
REPLAY_VERSION = 1
REPLAY_UNITS = {"length": "mm", "angle": "deg", "time": "s", "ratios": "peak |value| / limit"}
TRACK_COLUMNS = (["t_s"] + [f"{k}_mm" for k in "xyz"] + [f"th{k}_deg" for k in "xyz"]
                 + [f"ref_{k}_mm" for k in "xyz"] + [f"ref_th{k}_deg" for k in "xyz"]
                 + ["position_error_mm", "orientation_error_deg"])


def replay_scenario(taught: TaughtPath, scenario=None):
    """The scenario a path is replayed in: ``scenario`` when given, else the one the path was
    taught in (its provenance: the scenario, or the robot and PSVS configuration of older
    files), else paradigm 2."""
    from psvs_sim.optics import PSVSConfig
    from psvs_sim.scenario import Scenario, load_scenario

    if scenario is not None:
        return scenario
    prov = taught.provenance
    if isinstance(prov.get("scenario"), dict):
        return Scenario.from_dict(prov["scenario"], "the path file's provenance.scenario")
    if isinstance(prov.get("psvs_config"), dict):
        cfg = PSVSConfig.from_record(prov["psvs_config"], "the path file's provenance.psvs_config")
        return load_scenario("paradigm2", robot=prov.get("robot", "puma761"), psvs=cfg.to_dict(),
                             hand_eye={"kind": "config"})
    return load_scenario("paradigm2")


def replay_setup(taught: TaughtPath, tool: str = "taught", tool_length_m: float = 0.40, scenario=None):
    """(kinematics, world, T_flange_tool, T_tob_tool, q_seed) for replaying ``taught``.

    The robot and the PSVS as mounted (hand-eye transform) are those of
    :func:`replay_scenario`; the seed of the IK chain is the joint configuration of the teach
    run, so the replay keeps its arm configuration.
    """
    from psvs_sim.robot import Kinematics, solve_ik
    from psvs_sim.sim.world import build_world

    prov = taught.provenance
    scn = replay_scenario(taught, scenario)
    robot, cfg = scn.robot, scn.true_config()
    kin = Kinematics(robot)
    pin = prov.get("operator", {}).get("pin_length_m", 0.060) if isinstance(prov.get("operator"), dict) else 0.060
    T_flange_tool, T_tob_tool = tool_frames(tool, cfg.T_flange_cam, pin_length_m=float(pin), tool_length_m=tool_length_m)
    q_seed = prov.get("q_start_rad")
    if q_seed is None or len(q_seed) != kin.nq or not kin.limits.contains(q_seed):
        T0 = taught.poses()[0] @ T_tob_tool @ invert_pose(T_flange_tool)
        q_seed = solve_ik(kin, T0, "flange", restarts=40).q
    world = build_world(robot, cfg)
    return kin, world, T_flange_tool, T_tob_tool, np.asarray(q_seed, dtype=float)


def fig17(taught_tool: np.ndarray, tracked: np.ndarray, title: str):
    """Fig. 17: the recorded path as crosses (one every ten cycles), the tracked path as a line (mm, 3-D)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 6.0))
    ax = fig.add_subplot(projection="3d")
    rec = taught_tool[:, :3, 3] * 1000.0
    trk = tracked[:, :3, 3] * 1000.0
    ax.plot(rec[::10, 0], rec[::10, 1], rec[::10, 2], "x", color="tab:red", ms=6, label="recorded path (every 10th cycle)")
    ax.plot(trk[:, 0], trk[:, 1], trk[:, 2], "-", color="tab:blue", lw=1.0, label="tracked path")
    equal_axes(ax, np.vstack([rec, trk]), "X (mm)", "Y (mm)", "Z (mm)", title)
    return fig


def equal_axes(ax, points_mm: np.ndarray, xlabel: str, ylabel: str, zlabel: str, title: str) -> None:
    """One scale on all three axes (a flat piece looks flat), labels, title and legend."""
    lo, hi = points_mm.min(axis=0), points_mm.max(axis=0)
    half = 0.55 * float(np.max(hi - lo))
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_zlabel(zlabel)
    ax.set_title(title)
    ax.legend(loc="upper left")


def replay_file(path, out, speed: float = 1.0, tool: str = "taught", tool_length_m: float = 0.40,
                progress: bool = True, scenario=None) -> tuple[dict, dict]:
    """Load, check, replay and write ``tracked.csv``, ``replay.json`` and ``fig17.png`` into ``out``.

    Every check (file, reachability, limits) happens before the arm moves and before any
    file is written; each file is written atomically.
    """
    from pathlib import Path

    from psvs_sim.fileio import atomic_write_csv, atomic_write_figure, write_json_document
    from psvs_sim.pathfile import load_path

    t0 = time.perf_counter()
    taught = load_path(path)
    if progress:
        print(f"replay: read {len(taught)} samples ({taught.t_s[-1] - taught.t_s[0]:.1f} s) from {path} "
              f"in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    kin, world, T_flange_tool, T_tob_tool, q_seed = replay_setup(taught, tool, tool_length_m, scenario)
    t0 = time.perf_counter()
    plan = plan_replay(taught, kin, T_flange_tool, T_tob_tool, q_seed, speed=speed, progress=progress)
    plan_s = time.perf_counter() - t0
    if progress:
        print(f"replay: {len(taught)} samples -> {len(plan.tau_s)} cycles of {plan.cycle_s * 1000:.0f} ms, "
              f"speed {speed:g}, tool {tool}, planned in {plan_s:.2f} s", file=sys.stderr)
    res = run_replay(plan, world, kin, progress=progress)
    s = res.summary
    s["record_cycle_s"] = taught.record_cycle_s
    s["tool"] = tool
    s["planning_time_s"] = plan_s
    s["path_file"] = str(path)
    out = Path(out)
    pos, ang = _pose_errors(res.tracked_tool, plan.tool_targets)
    rows = [[float(t), *pose_to_state(a), *pose_to_state(b), float(p), float(g)]
            for t, a, b, p, g in zip(plan.tau_s, res.tracked_tool, plan.tool_targets, pos, ang)]
    written = {"csv": atomic_write_csv(out / "tracked.csv", TRACK_COLUMNS, rows)}
    written["scenario"] = replay_scenario(taught, scenario).save(out / "scenario.json")
    written["summary"] = write_json_document(out / "replay.json", REPLAY_SCHEMA, REPLAY_VERSION, REPLAY_UNITS, s)
    title = (f"Fig. 17: recorded (x) and tracked (line) path, {tool} tool\n"
             f"RMS {s['rms_error_mm']:.3f} mm, max {s['max_error_mm']:.3f} mm, replay cycle {plan.cycle_s * 1000:.0f} ms")
    written["figure"] = atomic_write_figure(out / "fig17.png", fig17(plan.recorded_tool, res.tracked_tool, title))
    return s, written
