"""The teach run: the servo loop keeps the moving TOB at the goal while its pose is recorded.

Set-up: the scenario ``paradigm2`` (:func:`psvs_sim.sim.servo.servo_setup`: world, PSVS with
its hand-eye mount, sensor, loop, PBVS controller), whose loop cycle is the paper's teaching
cycle, 70 ms ("servo loop (control plus recording)"). The arm starts at the paper's final
state (the end of paradigm 1), converged: the TOB at the servo goal. The pin
reaches from the TOB frame along its +z (tilted like the camera at the goal) down to the top
of the piece lying on the table; the path (:mod:`psvs_sim.teach.shapes`) starts there.

Moving target: the loop's camera exposures are where the TOB is seen, so the operator's
motion is a loop hook (:class:`psvs_sim.sim.disturbances.MovingTarget`) that puts the TOB at
the operator's pose of the exposure instant first; this is exact for a mocap body, which no
physics touches. A second hook (:class:`ExposureStamps`) stamps each frame with the arm's
joint angles at that instant (the robot controller's encoders) and the TOB's true pose.

Recording, every cycle (exactly k * 70 ms in simulated time): ``T_base_tob = FK(q_exposure)
@ T_flange_cam @ T_cam_tob`` (robot kinematics, hand-eye transform, vision) from the newest
frame; a cycle without a usable frame records nothing and is counted. Teaching accuracy
compares each record with the TOB's true pose at its exposure.

Feed-forward (``feedforward=True``, the default): PBVS alone lags a moving target by about
``v / lambda``. The controller adds the camera velocity of the TOB's translation in the base
frame, estimated by differencing consecutive recorded poses, exponentially averaged (weight
0.2 for the newest difference, the best of 1, 0.5, 0.3, 0.2, 0.1 on the trapezium).
Measured (``psvs-sim bench --only teach``): the servo's RMS distance of the moving TOB from
the goal drops from 17.6 mm to 2.1 mm (trapezium, seed 0).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from matplotlib.figure import Figure

from psvs_sim.control.pbvs import pbvs_twist_unchecked
from psvs_sim.errors import ConfigError, InvalidInputError, PsvsSimError, UnreachableError
from psvs_sim.fileio import atomic_write_figure
from psvs_sim.geometry import invert_pose, make_pose, pose_errors, rotation_angle
from psvs_sim.pathfile import TaughtPath, save_path
from psvs_sim.progress import Progress, note
from psvs_sim.robot import model_path
from psvs_sim.scenario import load_scenario
from psvs_sim.sim.sensing import true_T_cam_tob
from psvs_sim.sim.servo import T_CAM_TOB_DESIRED, servo_setup
from psvs_sim.teach.operator import Operator, OperatorParams
from psvs_sim.teach.replay_report import equal_axes
from psvs_sim.teach.shapes import SHAPES, TrapeziumPiece, UserShape, make_shape
from psvs_sim.validation import int_in_range

RECORD_CYCLE_S = 0.070
#: A teach run that lost the TOB in more of its cycles than this, or for longer at a stretch,
#: did not follow the path: it is refused (nothing written). The default runs lose none
#: (seed 0: trapezium and circle on the fast path, trapezium on rendered images).
MAX_LOST_FRACTION = 0.05
MAX_LOST_STRETCH_S = 1.0


class OperatorMotion:
    """The TOB's motion for the loop's moving-target hook: the present operator's hand."""

    def __init__(self, operator: Operator | None = None):
        self.operator = operator

    def reset(self, seed: int) -> None:
        pass  # an operator is drawn by whoever makes it (the teach run, Track's reset)

    def pose(self, t: float) -> np.ndarray:
        return self.operator.pose(t)


class ExposureStamps:
    """Loop hook: (scene time, joint angles, true T_base_tob) of each frame's exposure, by frame index."""

    def __init__(self, keep: int = 16):
        self.keep = keep
        self.stamps: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}

    def reset(self, loop, seed: int) -> None:
        self.stamps.clear()

    def after_exposure(self, loop, frame) -> None:
        world = loop.world
        self.stamps[frame.index] = (loop.time, world.q.copy(), world.T_world_tob)
        if len(self.stamps) > self.keep:
            self.stamps.pop(next(iter(self.stamps)))


class FeedForwardPBVS:
    """CONTROL's PBVS controller plus the camera velocity that follows the TOB's estimated translation.

    Only the translation is fed forward: the operator's wobble is slow and small, and a
    rotation rate differenced from rendered-image orientations (0.4 deg noise 70 ms apart) is
    mostly noise, enough to lose the target (measured: 11 of 120 cycles lost on a rendered
    run with it, none without; on the fast path both give about 2 mm RMS).
    """

    def __init__(self, base, T_flange_cam, smoothing: float = 0.2):
        self.base = base
        self.T_flange_cam = T_flange_cam
        self.smoothing = smoothing  # weight of the newest difference in the exponential average
        self.v_tob = np.zeros(3)  # TOB velocity in the base frame (m/s)

    @property
    def twist(self):
        return self.base.twist

    def observe(self, t_prev, T_prev, t, T) -> None:
        """Update the TOB velocity estimate from two recorded poses."""
        a = self.smoothing
        self.v_tob = (1 - a) * self.v_tob + a * (T[:3, 3] - T_prev[:3, 3]) / (t - t_prev)

    def act(self, loop) -> bool:
        res = loop.frame.result
        if res.status != "found":
            self.v_tob[:] = 0.0
            return self.base.act(loop)

        base = self.base
        R_wc = base.resolver.kin.forward(loop.world.q, "flange")[:3, :3] @ self.T_flange_cam[:3, :3]
        ff = np.concatenate([R_wc.T @ self.v_tob, np.zeros(3)])
        base.twist = pbvs_twist_unchecked(res.T_cam_tob, base.desired, base.gain) + ff
        loop.command(base.resolver.joint_velocities(loop.world.q, base.twist))
        return True


@dataclass
class TeachSetup:
    servo: object  # psvs_sim.sim.servo.ServoSetup
    operator: Operator
    controller: object
    stamps: ExposureStamps
    q0: np.ndarray
    shape: str
    piece: object
    T_base_piece: np.ndarray | None
    pin_length_m: float
    seed: int
    noise: bool
    provenance: dict = field(default_factory=dict)


def _table_top_z(model) -> float | None:
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
    if gid < 0:
        return None
    return float(model.geom_pos[gid][2] + model.geom_size[gid][2])


def make_operator(model, T_goal_tob, shape: str, params: OperatorParams | None, seed):
    """The operator for ``shape`` starting at the servo goal: (operator, piece or None, T_base_piece or None).

    When the scene has a table below, the pin's length is what reaches from the TOB at the
    goal (along its tilted +z) down to the top of the piece lying on it.
    """
    params = params or OperatorParams()
    z_axis = T_goal_tob[:3, 2]
    table = _table_top_z(model)
    if table is not None and z_axis[2] < -0.5:
        top = table + (TrapeziumPiece().thickness if isinstance(shape, str) and shape == "trapezium" else 0.0)
        params = OperatorParams(**{**params.to_dict(), "pin_length_m": (T_goal_tob[2, 3] - top) / -z_axis[2]})
    start = (T_goal_tob @ make_pose(t=[0.0, 0.0, params.pin_length_m]))[:3, 3]
    path, piece, T_piece = make_shape(shape, start)
    return Operator(path, T_goal_tob[:3, :3], params, rng=seed), piece, T_piece


def teach_setup(shape: str = "trapezium", seed: int = 0, noise: bool = True, mode: str = "fast",
                feedforward: bool = True, params: OperatorParams | None = None,
                record_cycle_s: float = RECORD_CYCLE_S, scenario=None) -> TeachSetup:
    """The teach scene of ``shape`` (a name of :data:`~psvs_sim.teach.shapes.SHAPES` or a
    :class:`~psvs_sim.teach.shapes.UserShape`) in ``scenario`` (default ``paradigm2``, with the
    sensor ``mode``/``noise`` and the ``record_cycle_s`` given; see the module docstring)."""
    seed = int_in_range(seed, "seed", 0, 2**63 - 1)
    if not isinstance(shape, UserShape) and shape not in SHAPES:
        raise ConfigError(f"shape must be one of {list(SHAPES)} or a UserShape, got {shape!r}")
    if scenario is None:
        scenario = load_scenario("paradigm2", sensor={"mode": mode, "noise": bool(noise)},
                                 timing={"control_dt_s": record_cycle_s})
    # The piece is part of the simulated scene, so its pose (from the table and the servo
    # goal) is found before the world is compiled.
    bare_scene = mujoco.MjModel.from_xml_path(str(model_path(scenario.robot, scene=True)))
    operator, piece, T_piece = make_operator(bare_scene, scenario.T_world_tob(), shape, params, seed)
    extras = None if piece is None else (lambda spec: piece.add_to_spec(spec, T_piece))
    stamps = ExposureStamps()
    servo = servo_setup(scenario, extras=extras, motion=OperatorMotion(operator), hooks=(stamps,))
    world = servo.world
    params = operator.params
    path = operator.path
    controller = FeedForwardPBVS(servo.controller, servo.belief_config.T_flange_cam) if feedforward else servo.controller
    provenance = {
        "created_by": "psvs-sim teach",
        "shape": shape.to_dict() if hasattr(shape, "to_dict") else shape,
        "seed": int(seed),
        "sensor_noise": bool(scenario.sensor.noise),
        "sensor_mode": scenario.sensor.mode,
        "feedforward": bool(feedforward),
        "robot": world.robot,
        "psvs_config": world.config.to_dict(),
        "operator": params.to_dict(),
        "timing": servo.loop.timing.to_dict(),
        "q_start_rad": servo.q0.tolist(),
        "T_base_piece": None if T_piece is None else T_piece.tolist(),
        "path_length_m": path.length,
        "scenario": scenario.to_dict(),
    }
    name = shape if isinstance(shape, str) else "points"
    return TeachSetup(servo, operator, controller, stamps, servo.q0, name, piece, T_piece, params.pin_length_m,
                      seed, scenario.sensor.noise, provenance)


@dataclass
class TeachRun:
    taught: TaughtPath
    summary: dict
    tracking_error_mm: np.ndarray  # per cycle: true camera-to-TOB position error vs the goal


def run_teach(setup: TeachSetup, progress: bool = True) -> TeachRun:
    """Drive the TOB along the path while the servo follows; record every cycle (see module docstring)."""
    loop, world, kin = setup.servo.loop, setup.servo.world, setup.servo.kin
    op, ctl = setup.operator, setup.controller
    T_fc = setup.servo.belief_config.T_flange_cam
    setup.servo.reset(setup.q0, setup.seed)
    times, recorded, truth = [], [], []
    track_pos, track_rot = [], []
    lost = stretch = longest = 0
    longest_end = 0.0
    last = None
    n_cycles = int(np.ceil(op.duration / loop.timing.control_dt - 1e-9))
    wall0 = time.perf_counter()
    with Progress("teach", n_cycles, unit="cycles", enabled=progress) as bar:
        for _ in range(n_cycles):
            ctl.act(loop)
            loop.run_cycle()  # the moving-target hook puts the TOB where the operator holds it now
            res = loop.frame.result
            if res.status == "found":
                _, q_exp, T_true = setup.stamps.stamps[loop.frame.index]
                T_rec = kin.forward(q_exp, "flange") @ T_fc @ res.T_cam_tob
                if last is not None and isinstance(ctl, FeedForwardPBVS):
                    ctl.observe(last[0], last[1], loop.time, T_rec)
                last = (loop.time, T_rec)
                times.append(loop.time)
                recorded.append(T_rec)
                truth.append(T_true)
                stretch = 0
            else:
                lost += 1
                stretch += 1
                if stretch > longest:
                    longest, longest_end = stretch, loop.time
            E = invert_pose(T_CAM_TOB_DESIRED) @ true_T_cam_tob(world)
            track_pos.append(np.linalg.norm(E[:3, 3]) * 1000.0)
            track_rot.append(np.degrees(rotation_angle(E[:3, :3])))
            bar.update(text=f"t = {loop.time:.2f} / {op.duration:.2f} s, {len(times)} samples, "
                            f"servo error {track_pos[-1]:.2f} mm, {res.status}")
    wall = time.perf_counter() - wall0

    if len(times) < 2:
        raise PsvsSimError(f"the TOB was lost in {lost} of {n_cycles} cycles: fewer than 2 samples recorded")
    cycle = loop.timing.control_dt
    if lost > MAX_LOST_FRACTION * n_cycles or longest * cycle > MAX_LOST_STRETCH_S:
        raise UnreachableError(
            f"the arm could not follow the path: the TOB was lost in {lost} of {n_cycles} cycles "
            f"({100 * lost / n_cycles:.1f} %, at most {100 * MAX_LOST_FRACTION:g} % allowed), the longest stretch "
            f"{longest * cycle:.2f} s up to t = {longest_end:.2f} s (at most {MAX_LOST_STRETCH_S:g} s); "
            f"the samples cover {times[-1] - times[0]:.1f} of {op.duration:.1f} s; nothing written "
            "(keep the path within the arm's reach and the camera's view)")
    recorded, truth = np.array(recorded), np.array(truth)
    pos, ang = pose_errors(recorded, truth)
    pos, ang = pos * 1000.0, np.degrees(ang)
    t = np.array(times)
    summary = {
        "shape": setup.shape,
        "seed": setup.seed,
        "sensor_noise": setup.noise,
        "feedforward": isinstance(ctl, FeedForwardPBVS),
        "samples": int(len(t)),
        "lost_cycles": int(lost),
        "record_cycle_s": cycle,
        "record_times_on_grid": bool(np.allclose(t / cycle, np.round(t / cycle), atol=1e-9)),
        "duration_s": float(op.duration),
        "path_length_mm": float(op.path.length * 1000.0),
        "pin_length_mm": float(setup.pin_length_m * 1000.0),
        "teach_rms_error_mm": float(np.sqrt(np.mean(pos**2))),
        "teach_max_error_mm": float(pos.max()),
        "teach_rms_orientation_error_deg": float(np.sqrt(np.mean(ang**2))),
        "teach_max_orientation_error_deg": float(ang.max()),
        "servo_tracking_rms_mm": float(np.sqrt(np.mean(np.square(track_pos)))),
        "servo_tracking_max_mm": float(np.max(track_pos)),
        "servo_tracking_rms_deg": float(np.sqrt(np.mean(np.square(track_rot)))),
        "max_joint_velocity_ratio": float(loop.peak_velocity_ratio),
        "max_joint_acceleration_ratio": float(loop.peak_acceleration_ratio),
        "simulated_time_s": float(loop.time),
        "wall_time_s": float(wall),
        "realtime_factor": float(loop.time / wall) if wall > 0 else None,
    }
    provenance = {**setup.provenance, "teach_summary": summary}
    taught = TaughtPath.from_poses(t, recorded, cycle, provenance, truth_poses=truth)
    return TeachRun(taught, summary, np.asarray(track_pos))


def path_figure(taught: TaughtPath, true_dense: np.ndarray | None, title: str):
    """3-D figure in mm: recorded path as crosses (one every ten cycles), the true TOB path as a line."""
    fig = Figure(figsize=(7.5, 6.0))
    ax = fig.add_subplot(projection="3d")
    rec = taught.states[:, :3]
    ax.plot(rec[::10, 0], rec[::10, 1], rec[::10, 2], "x", color="tab:red", ms=6, label="recorded (every 10th cycle)")
    if true_dense is not None:
        ax.plot(true_dense[:, 0], true_dense[:, 1], true_dense[:, 2], "-", color="tab:blue", lw=1.0, label="true TOB path")

    equal_axes(ax, rec if true_dense is None else np.vstack([rec, true_dense]), "X (mm)", "Y (mm)", "Z (mm)", title)
    return fig


def true_path_mm(operator: Operator, dt: float = 0.01) -> np.ndarray:
    """(N, 3) the TOB's true positions (mm, base frame) every ``dt`` seconds."""
    t = np.arange(0.0, operator.duration, dt)
    return operator.poses(t)[:, :3, 3] * 1000.0


def figure_path(out) -> Path:
    """Where :func:`teach_to_file` puts the figure of the path file ``out``: beside it, ``<stem>.png``."""
    return Path(out).with_suffix(".png")


def teach_to_file(out, shape: str = "trapezium", seed: int = 0, noise: bool = True, mode: str = "fast",
                  feedforward: bool = True, progress: bool = True, scenario=None) -> tuple[dict, dict]:
    """Teach ``shape`` and write the path file ``out`` and its figure beside it (``<out stem>.png``);
    the scenario it ran is in the file's provenance (``scenario``). ``scenario`` (default
    paradigm 2 with ``mode`` and ``noise``) sets the world, sensor and cycle.

    Returns (summary, written paths). Nothing is written unless the run finished.
    """
    out = Path(out)
    if figure_path(out) == out:
        raise InvalidInputError(f"the path file {out} and its figure would be the same file; give the path file a .json name")
    setup = teach_setup(shape, seed=seed, noise=noise, mode=mode, feedforward=feedforward, scenario=scenario)
    shape, spec = setup.shape, setup.servo.scenario.sensor
    note("teach", f"{shape}, {setup.operator.path.length * 1000:.0f} mm path, {setup.operator.duration:.1f} s, "
                  f"scenario {setup.servo.scenario.name}, sensor {spec.mode}, noise {'on' if spec.noise else 'off'}",
         enabled=progress)
    try:
        run = run_teach(setup, progress=progress)
    finally:
        setup.servo.close()
    s = run.summary
    title = (f"Teaching by showing ({shape}): recorded vs true TOB path\n"
             f"RMS {s['teach_rms_error_mm']:.3f} mm, max {s['teach_max_error_mm']:.3f} mm, {s['samples']} samples every "
             f"{s['record_cycle_s'] * 1000:.0f} ms")
    fig = path_figure(run.taught, true_path_mm(setup.operator), title)
    written = {"path": save_path(out, run.taught)}
    written["figure"] = atomic_write_figure(figure_path(out), fig)
    return s, written
