"""``psvs-sim demo``: the main job on the default scene.

Load the default scene (the PUMA 761), move the arm with a smooth (Ruckig) joint motion,
executed by the position actuators in MuJoCo physics, to the IK solution of the paper's initial state,
render one headless image from the ``overview`` camera, and write ``overview.png`` and
``summary.json`` into ``--out``. Then the paper's paradigm 1 (``psvs-sim servo``, fast
path, default sensor noise): PBVS from the initial to the final state, its files (Figs.
14-16, ``run.csv``, its own ``summary.json``) in ``--out/servo/``, its key figures in the
demo summary under ``servo``. Then the paper's paradigm 2 (:mod:`psvs_sim.teach.story`):
teaching by showing on the trapezium piece (``--out/teach/``) and its real-time replay
(``--out/replay/``, Fig. 17), key figures under ``teach`` and ``replay``. Finally
``report.md``: the whole story with its figures.
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np

from psvs_sim.cli.servo import run_paradigm1
from psvs_sim.errors import UnreachableError
from psvs_sim.fileio import atomic_write_png, atomic_write_text, write_json_document
from psvs_sim.geometry import make_pose, pose_to_state, rotation_angle, state_to_pose
from psvs_sim.robot import DEFAULT_ROBOT, Kinematics, load_spec, solve_ik
from psvs_sim.robot.motion import JointTrajectory, execute
from psvs_sim.robot.workspace import singularity_margins
from psvs_sim.sensor.mujoco_camera import make_lean
from psvs_sim.sim.servo import PAPER_INITIAL_STATE
from psvs_sim.teach.story import run_stages
from psvs_sim.validation import int_in_range

SUMMARY_SCHEMA = "psvs_sim.demo_summary"
STATE_UNITS = "x, y, z mm; thx, thy, thz deg; flange in the base frame, R = Rz(thz) Ry(thy) Rx(thx)"


def add_arguments(p) -> None:
    p.add_argument("--out", default="runs/demo/", help="output folder (default runs/demo/)")
    p.add_argument("--scenario", default="paradigm1",
                   help="the scenario of the servo stage (a bundled name or a file; default paradigm1)")
    p.add_argument("--width", type=int, default=640, help="image width in pixels")
    p.add_argument("--height", type=int, default=480, help="image height in pixels")


def run(args) -> int:
    # The paper's arm: the PUMA 560's joint 5 cannot bend far enough for its initial state.
    robot = DEFAULT_ROBOT
    width = int_in_range(args.width, "--width", 16, 4096)
    height = int_in_range(args.height, "--height", 16, 4096)
    out = args.outputs.folder("--out", args.out)
    log = lambda msg: print(f"demo: {msg}", file=sys.stderr)  # noqa: E731

    spec = load_spec(robot, scene=True)
    make_lean(spec, width, height)
    model = spec.compile()
    data = mujoco.MjData(model)
    home = model.key("home")
    mujoco.mj_resetDataKeyframe(model, data, home.id)
    kin = Kinematics(robot)

    target = state_to_pose(PAPER_INITIAL_STATE)
    ik = solve_ik(kin, target, q0=home.qpos)
    if not ik.success:
        raise UnreachableError(f"the paper's initial state is out of reach of {robot}: {ik.message}")
    log(f"IK: q = {np.degrees(ik.q).round(2).tolist()} deg, residual {ik.position_error_m:.2e} m")
    trajectory = JointTrajectory(home.qpos, ik.q, kin.limits)
    log(f"moving {trajectory.duration:.2f} s at {1.0 / model.opt.timestep:.0f} Hz physics")
    tracking = execute(model, data, trajectory, kin=kin)
    mujoco.mj_forward(model, data)

    T_flange = make_pose(data.site("flange").xmat.reshape(3, 3), data.site("flange").xpos)
    achieved = pose_to_state(T_flange)
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, camera="overview")
        image = renderer.render()
    png = atomic_write_png(out / "overview.png", image)
    margins = singularity_margins(kin, data.qpos)

    log("paradigm 1: PBVS servo from the paper's initial to its final state")
    servo = run_paradigm1(out / "servo", scenario=args.scenario)

    story, teach_md = run_stages(out)
    summary = write_json_document(
        out / "summary.json", SUMMARY_SCHEMA, 1,
        {"target_state": STATE_UNITS, "achieved_state": STATE_UNITS,
         "other fields": "the unit ends the name: _m, _mm, _rad, _deg, _s, _nm"},
        {
            "robot": robot,
            "target_state": list(PAPER_INITIAL_STATE),
            "achieved_state": np.round(achieved, 6).tolist(),
            "position_error_mm": float(np.linalg.norm(T_flange[:3, 3] - target[:3, 3]) * 1000.0),
            "orientation_error_deg": float(np.degrees(rotation_angle(T_flange[:3, :3].T @ target[:3, :3]))),
            "ik": {"success": bool(ik.success), "position_error_m": ik.position_error_m,
                   "orientation_error_rad": ik.orientation_error_rad, "iterations": ik.iterations,
                   "q_deg": np.degrees(ik.q).round(6).tolist()},
            "joint_limit_margin_min_deg": float(np.degrees(kin.limits.margin(data.qpos).min())),
            "singularity_margins": margins,
            "tracking": {"duration_s": tracking.duration_s, "steps": tracking.steps,
                         "timestep_s": float(model.opt.timestep),
                         "max_error_rad": tracking.max_error_rad, "rms_error_rad": tracking.rms_error_rad,
                         "final_error_rad": tracking.final_error_rad, "max_torque_nm": tracking.max_torque_nm},
            "files": {"overview_png": png.name, "servo": "servo/", "teach": "teach/", "replay": "replay/",
                      "report": "report.md"},
            "servo": {k: servo[k] for k in ("converged", "convergence_time_s", "cycles", "final_position_error_mm",
                                            "final_orientation_error_deg", "final_state", "max_joint_velocity_ratio",
                                            "max_joint_acceleration_ratio")},
            "teach": {k: story["teach"][k] for k in ("samples", "lost_cycles", "record_cycle_s", "teach_rms_error_mm",
                                                     "teach_max_error_mm", "servo_tracking_rms_mm")},
            "replay": {k: story["replay"][k] for k in ("replay_samples", "replay_cycle_s", "rms_error_mm", "max_error_mm",
                                                       "rms_orientation_error_deg", "peak_velocity_ratio",
                                                       "peak_acceleration_ratio", "realtime_factor")},
        })
    report = _report(servo, teach_md)

    atomic_write_text(out / "report.md", report)
    log(f"reached the initial state to {np.linalg.norm(T_flange[:3, 3] - target[:3, 3]) * 1e3:.4f} mm; "
        f"tracking error max {tracking.max_error_rad:.2e} rad")
    log(f"wrote {args.outputs.final(png)}, {args.outputs.final(summary)} and {args.outputs.final(out / 'report.md')}")
    return 0


def _report(servo: dict, teach_md: str) -> str:
    """``report.md``: paradigm 1 (the servo) and paradigm 2 (teach and replay), with their figures."""
    return f"""# psvs-sim demo

The simulated PSVS of Pachidis & Lygouras (2007) on a PUMA 761 in MuJoCo, running the
paper's two real-time paradigms (Section VI-E). Overview of the scene at the start:

![overview](overview.png)

## Paradigm 1: pose-based visual servoing (Figs. 14-16)

From the paper's initial state the PBVS loop (28 ms cycle, 60 Hz camera) brings the TOB
frame parallel to the camera frame, 550 mm along its axis.

| servo | value |
| --- | --- |
| converged | {servo['converged']} (after {servo['convergence_time_s']} s, {servo['cycles']} cycles) |
| final position / orientation error | {servo['final_position_error_mm']:.3f} mm / {servo['final_orientation_error_deg']:.3f} deg |
| final state (x, y, z mm; thx, thy, thz deg) | {', '.join(f'{v:.3f}' for v in servo['final_state'])} |
| peak joint velocity / acceleration ratio | {servo['max_joint_velocity_ratio']:.3f} / {servo['max_joint_acceleration_ratio']:.3f} |

![Fig. 14 initial](servo/fig14_initial.png) ![Fig. 14 final](servo/fig14_final.png)

![Fig. 15](servo/fig15_translation.png)

![Fig. 16](servo/fig16_velocity.png)

{teach_md}"""
