"""Planning the replay of a taught path, all of it before the arm moves.

1. **Tool**: the tool frame on the flange, ``T_flange_tool``, and where it must be relative to
   each recorded TOB pose, ``T_tob_tool``. ``taught`` (default) is the servo goal point:
   ``T_flange_tool = T_flange_cam @ T_cam_tob*`` (d_des along the camera axis) and
   ``T_tob_tool = I``, so the arm repeats the taught motion. ``pin`` is the welding-style
   option: a straight tool of ``tool_length_m`` along flange +z whose tip follows the TOB's
   pin tip (``T_tob_tool`` = the pin offset), torch axis along the pin.
2. **Resampling** to the replay cycle with smoothing (:func:`psvs_sim.teach.resample.resample_poses`,
   speed factor): the recorded tremor and sensor noise have jerks no arm has.
3. **Inverse kinematics** of every replay sample, each warm-started from the previous solution
   (Pinocchio, :func:`psvs_sim.robot.solve_ik_path`). A sample without a solution, or a joint jump
   between neighbours (a change of arm configuration), makes the whole path unreachable:
   :class:`~psvs_sim.errors.UnreachableError` lists the offending recorded samples (IK of the
   recorded samples themselves) or replay samples, and the arm never moves.
4. **Joint reference**: each joint's IK samples through the least-smoothed cubic smoothing
   spline within 80 % of its acceleration and jerk limits (:func:`joint_reference`). A path
   faster than 80 % of a velocity limit, or one whose smoothing moves the tool more than
   ``max_deviation_m`` (2 mm) off the path, is refused the same way (the message says which
   speed factor fits, or to slow down). A run-up from rest (:func:`lead_in`) reaches the
   path's first state at tau = 0.

The run is :mod:`psvs_sim.teach.replay`. Every step is linear in the path's length, in time and
memory (the smoothing splines are banded solves, :mod:`psvs_sim.teach.smoothing`), and reports
its progress when asked (``progress``): a long path takes a while before the arm moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory
from scipy.interpolate import CubicSpline

from psvs_sim.errors import ConfigError, UnreachableError
from psvs_sim.geometry import invert_pose, make_pose, pose_errors
from psvs_sim.optics import PSVSConfig
from psvs_sim.pathfile import TaughtPath
from psvs_sim.progress import Progress
from psvs_sim.robot import Kinematics, solve_ik, solve_ik_path
from psvs_sim.scenario import Scenario, load_scenario
from psvs_sim.sim.world import build_world
from psvs_sim.teach.resample import SMOOTHING_STEPS, grid_length, least_smoothing_spline, resample_poses
from psvs_sim.validation import positive

TOOLS = ("taught", "pin")
#: Largest joint step (rad) between neighbouring IK samples accepted as the same arm configuration.
MAX_JOINT_STEP_RAD = 0.5
#: Replay samples solved between two progress reports (a few milliseconds of IK).
_IK_CHUNK = 256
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


def _ik_chain(kin, targets, q_seed, what: str, times, bar: Progress) -> tuple[np.ndarray, list[str]]:
    """Warm-started IK along a sequence of flange targets; returns (q (N, n), problems).
    ``bar`` advances by one step per :data:`_IK_CHUNK` targets."""
    qs = np.empty((len(targets), kin.nq))
    ok = np.empty(len(targets), dtype=bool)
    pos, rot = np.empty(len(targets)), np.empty(len(targets))
    q = np.asarray(q_seed, dtype=float)
    # In chunks, each seeded with the last solution of the one before: the same chain, with a
    # progress report between chunks.
    for start in range(0, len(targets), _IK_CHUNK):
        stop = min(start + _IK_CHUNK, len(targets))
        r = solve_ik_path(kin, targets[start:stop], "flange", q, position_tol=1e-7, orientation_tol=1e-7)
        qs[start:stop], ok[start:stop], pos[start:stop], rot[start:stop] = (
            r.q, r.success, r.position_error_m, r.orientation_error_rad)
        q = r.q[-1]
        bar.update(text=f"inverse kinematics of {what}s: {stop}/{len(targets)}")
    problems: list[str] = []
    steps = np.abs(np.diff(np.vstack([np.asarray(q_seed, dtype=float), qs]), axis=0))
    for i in np.flatnonzero(~ok | (np.max(steps, axis=1) > MAX_JOINT_STEP_RAD)):
        if not ok[i]:
            problems.append(f"{what} {i} (t = {times[i]:.3f} s): no inverse kinematics solution "
                            f"(residual {pos[i] * 1000:.2f} mm, {np.degrees(rot[i]):.2f} deg)")
        elif i > 0:
            j = int(np.argmax(steps[i]))
            problems.append(f"{what} {i} (t = {times[i]:.3f} s): joint {j + 1} would jump by "
                            f"{np.degrees(qs[i, j] - qs[i - 1, j]):.1f} deg (the arm would change configuration)")
    return qs, problems


def _check_outliers(t_s, recorded_tool, cycle_s: float, speed: float, bar: Progress, most: int = 10):
    """The smoothed, resampled path ``(tau, tool poses)``, after checking that every recorded
    sample lies on it (within :data:`MAX_SAMPLE_DEVIATION_M` and ``_DEG``).

    An outlier (a misread pose, an edited file) would be smoothed away unseen, and it drags
    the smoothing of its neighbours with it; so the worst sample beyond the limits is set
    aside and the rest smoothed again, up to ``most`` times, and the ones set aside are
    refused by name before any IK. ``bar`` advances by :data:`SMOOTHING_STEPS` per smoothing.
    """
    keep = np.ones(len(t_s), dtype=bool)
    outliers: list[str] = []
    while True:
        tau, grid, smoothed = resample_poses(t_s[keep], recorded_tool[keep], cycle_s, speed, smooth=True,
                                             at_samples=True, progress=bar)
        rec = recorded_tool[keep]
        pos, ang = pose_errors(rec, smoothed)
        ang = np.degrees(ang)
        score = np.maximum(pos / MAX_SAMPLE_DEVIATION_M, ang / MAX_SAMPLE_DEVIATION_DEG)
        j = int(np.argmax(score))
        if score[j] <= 1.0 or len(outliers) == most or keep.sum() <= 2:
            break
        i = int(np.flatnonzero(keep)[j])
        outliers.append(f"samples[{i}] (t = {t_s[i]:.3f} s): {pos[j] * 1000:.1f} mm and {ang[j]:.1f} deg "
                        f"off the smoothed path")
        bar.note(f"set aside {outliers[-1]}; smoothing the rest again")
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
    cycle_s = positive(cycle_s, "replay cycle_s")
    speed = positive(speed, "speed factor")
    T_tool_flange = invert_pose(T_flange_tool)
    recorded_tool = taught.poses() @ T_tob_tool
    # One bar for the whole planning (a redrawn line, or a line per tenth in a log): the
    # smoothing's steps, the IK's chunks, the joints and the deviation check.
    chunks = -(-grid_length((taught.t_s[-1] - taught.t_s[0]) / speed, cycle_s) // _IK_CHUNK)
    with Progress(f"replay: planning {len(taught)} samples", SMOOTHING_STEPS + chunks + kin.nq + 1, unit="steps",
                  enabled=progress) as bar:
        tau, tool_targets = _check_outliers(taught.t_s, recorded_tool, cycle_s, speed, bar)
        q, problems = _ik_chain(kin, tool_targets @ T_tool_flange, q_seed, "replay sample", tau, bar)
        if problems:
            # Name the recorded samples a user can look up in the file, when they are the cause.
            bar.note(f"{len(problems)} replay samples cannot be followed; solving the recorded samples to name them")
            _, rec_problems = _ik_chain(kin, recorded_tool @ T_tool_flange, q_seed, "recorded sample", taught.t_s,
                                        bar)
            if rec_problems:
                _raise_problems(rec_problems, len(taught), "recorded samples")
            _raise_problems(problems, len(tau), "replay samples")
        q, qd, qdd, ratios = _joint_reference(tau, q, kin.limits, speed, len(taught), bar)
        # What the smoothing costs at the tool: too much means the path is too fast for the arm.
        smoothed_tool = kin.forward_many(q, "flange") @ T_flange_tool
        dev = np.linalg.norm(smoothed_tool[:, :3, 3] - tool_targets[:, :3, 3], axis=1)
        bar.update(text="deviation check")
    ratios["smoothing_max_deviation_mm"] = float(dev.max() * 1000.0)
    if dev.max() > max_deviation_m:
        k = int(np.argmax(dev))
        raise UnreachableError(
            f"at speed factor {speed:g} the path needs more joint acceleration or jerk than the limits allow: "
            f"keeping within them would move the tool {dev[k] * 1000:.2f} mm off the path at t = {tau[k]:.3f} s "
            f"(allowed {max_deviation_m * 1000:.2f} mm); the arm did not move (try a smaller --speed)"
        )
    lead = lead_in(q[0], qd[0], qdd[0], kin.limits, cycle_s)
    return ReplayPlan(tau, tool_targets, q, qd, qdd, cycle_s, speed, np.asarray(T_flange_tool, dtype=float),
                      (taught.t_s - taught.t_s[0]) / speed, recorded_tool, ratios, lead)


def _joint_reference(tau, q, lim, speed: float, n_samples: int, bar: Progress):
    """(q, qd, qdd, limit ratios) of the joint reference of the IK samples ``q``, after checking
    the velocity before and every limit after the smoothing; ``bar`` advances per joint."""
    raw_qd = CubicSpline(tau, q)(tau, 1)
    ratio_v = float(np.max(np.abs(raw_qd) / lim.velocity))
    if ratio_v > LIMIT_MARGIN:
        k, j = np.unravel_index(int(np.argmax(np.abs(raw_qd) / lim.velocity)), raw_qd.shape)
        raise UnreachableError(
            f"replay at speed factor {speed:g} needs joint {j + 1} at {ratio_v:.2f} times its velocity limit "
            f"at t = {tau[k]:.3f} s; the arm did not move (a speed factor of at most {speed * LIMIT_MARGIN / ratio_v:.3g} fits)"
        )
    n = q.shape[1]
    q_ref, qd, qdd, qddd = (np.empty_like(q) for _ in range(4))
    for j in range(n):
        sp = joint_reference(tau, q[:, j], lim.acceleration[j], lim.jerk[j])
        for out, nu in zip((q_ref, qd, qdd, qddd), range(4)):
            out[:, j] = sp(tau, nu)
        bar.update(text=f"joint reference {j + 1}/{n}")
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
            f"at speed factor {speed:g} the path ({n_samples} samples, {tau[-1]:.3f} s of replay) needs "
            f"{v:.2f} times the joints' {k} limit; the arm did not move (try a smaller --speed or a longer path)"
        )
    return q_ref, qd, qdd, ratios


def lead_in(q0, qd0, qdd0, limits, cycle_s: float, scale: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A jerk-limited run-up from rest that arrives at the path's first state (q0, qd0, qdd0) at tau = 0.

    The recorded path starts moving (a hand is never still), the arm starts at rest. Ruckig's
    velocity interface brakes the time-reversed start state ``(q0, -qd0, qdd0)`` to rest
    within ``scale`` times the limits; played backwards that is a run-up ending exactly in
    the start state. Returned on the replay grid tau = -K cycle_s .. -cycle_s: (q, qd, qdd),
    each (K, n), first row at rest; K = 0 when the path starts at rest.
    """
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


def replay_scenario(taught: TaughtPath, scenario=None):
    """The scenario a path is replayed in: ``scenario`` when given, else the one the path was
    taught in (its provenance: the scenario, or the robot and PSVS configuration of older
    files), else paradigm 2."""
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
