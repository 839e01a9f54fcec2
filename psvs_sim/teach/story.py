"""The teach-and-replay part of ``psvs-sim demo``: teach the trapezium, replay it, report.

:func:`run_stages` writes into ``out``: ``teach/trapezium.json`` (the path file) and
``teach/trapezium.png`` (recorded vs true path), ``replay/`` (``tracked.csv``,
``replay.json``, ``fig17.png``), ``teach/overview.png`` (the arm at the end of the replay,
the piece's edges and the recorded path drawn into the scene), and returns the summaries
and the Markdown section of the demo report.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from psvs_sim.fileio import atomic_write_png
from psvs_sim.geometry import make_pose, transform_points
from psvs_sim.pathfile import load_path
from psvs_sim.progress import note
from psvs_sim.teach.replay_plan import replay_setup
from psvs_sim.teach.replay_report import replay_file
from psvs_sim.teach.shapes import TrapeziumPiece
from psvs_sim.teach.teach import teach_to_file


def _draw_polyline(scene, points, rgba, width_m: float) -> None:
    """Append capsules joining ``points`` (N, 3) to a ``mujoco.MjvScene`` (visual only, not in the model)."""
    for a, b in zip(points[:-1], points[1:]):
        if scene.ngeom >= scene.maxgeom or np.linalg.norm(b - a) < 1e-6:
            continue
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                            np.asarray(rgba, dtype=np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, width_m, a, b)
        scene.ngeom += 1


def overview_image(world, piece: TrapeziumPiece | None, T_base_piece, path_points_m, pin=None, width=640, height=480):
    """The ``overview`` camera's view with the piece's edges (grey), a path (red) and the pin (``(a, b)``) drawn in."""
    with mujoco.Renderer(world.model, height, width, max_geom=20000) as r:
        r.update_scene(world.data, camera="overview")
        if piece is not None:
            c = transform_points(T_base_piece, piece.corners())
            _draw_polyline(r.scene, np.vstack([c, c[:1]]) - [0.0, 0.0, 0.002], (0.8, 0.8, 0.85, 1.0), 0.002)
        _draw_polyline(r.scene, np.asarray(path_points_m)[::3], (0.9, 0.1, 0.1, 1.0), 0.004)
        if pin is not None:
            _draw_polyline(r.scene, np.asarray(pin), (0.7, 0.7, 0.7, 1.0), 0.002)
        return r.render().copy()


def run_stages(out, seed: int = 0, progress: bool = True) -> tuple[dict, str]:
    """Teach the trapezium, replay it, write the files; returns (summaries, Markdown section)."""
    out = Path(out)
    note("demo", "teaching by showing: the operator drives the TOB along the trapezium piece", enabled=progress)
    teach, t_files = teach_to_file(out / "teach" / "trapezium.json", "trapezium", seed=seed, progress=progress)
    note("demo", "replaying the taught path at the 28 ms cycle", enabled=progress)
    replay, r_files = replay_file(t_files["path"], out / "replay", progress=progress)
    image = _replay_overview(t_files["path"])
    ov = atomic_write_png(out / "teach" / "overview.png", image)
    files = {"teach_path": t_files["path"], "teach_figure": t_files["figure"], "overview": ov, **r_files}
    rel = {k: Path(v).relative_to(out).as_posix() for k, v in files.items()}
    md = f"""## Teaching by showing (paper Section VI-E, Fig. 17)

An operator (simulated hand: minimum-jerk strokes at about 15 mm/s, pauses at the corners,
0.1 mm tremor at 8-12 Hz, 0.3 deg wobble) drives the TOB's pin along the edges of the
trapezium piece (b1 = 451 mm, b2 = 366 mm, h = 45 mm, on the table). The PSVS servo keeps the
moving TOB at the goal (PBVS plus the TOB's estimated velocity as feed-forward) while its
pose in the robot base frame is recorded every {teach['record_cycle_s'] * 1000:.0f} ms.

| teaching | value |
| --- | --- |
| samples (70 ms) | {teach['samples']} ({teach['lost_cycles']} cycles without a pose) |
| recorded vs true TOB path, RMS / max | {teach['teach_rms_error_mm']:.3f} mm / {teach['teach_max_error_mm']:.3f} mm |
| orientation, RMS | {teach['teach_rms_orientation_error_deg']:.3f} deg |
| servo: moving TOB from the goal, RMS / max | {teach['servo_tracking_rms_mm']:.1f} mm / {teach['servo_tracking_max_mm']:.1f} mm |

![recorded vs true path]({rel['teach_figure']})

The arm then replays the path in real time: resampled to the 28 ms cycle (smoothing
splines), inverse kinematics per sample, smoothed within the joint limits, Ruckig
position streaming into the MuJoCo arm.

| replay | value |
| --- | --- |
| cycles (28 ms) | {replay['replay_samples']} |
| tracked vs recorded path, RMS / max | {replay['rms_error_mm']:.3f} mm / {replay['max_error_mm']:.3f} mm |
| orientation, RMS | {replay['rms_orientation_error_deg']:.3f} deg |
| peak joint velocity / acceleration ratio | {replay['peak_velocity_ratio']:.3f} / {replay['peak_acceleration_ratio']:.3f} |
| real-time factor (simulated / wall time) | {replay['realtime_factor']:.1f} |

Most of the replay error is the hand's 8-12 Hz tremor, recorded faithfully and smoothed
away (no arm within its jerk limits follows it): the tool stays within
{replay['reference_rms_error_mm']:.3f} mm RMS of the smoothed reference it is given.

![Fig. 17]({rel['figure']})

![overview]({rel['overview']})

Files: [`{rel['teach_path']}`]({rel['teach_path']}) (taught path), [`{rel['csv']}`]({rel['csv']}),
[`{rel['summary']}`]({rel['summary']}).
"""
    return {"teach": teach, "replay": replay, "files": {k: str(v) for k, v in files.items()}}, md


def _replay_overview(path_file) -> np.ndarray:
    """Overview render: the arm at the start of the taught path, the piece's edges and the recorded path."""
    taught = load_path(path_file)
    kin, world, *_, q_seed = replay_setup(taught)
    world.set_tob_pose(taught.poses()[0])
    world.set_joint_state(q_seed)
    T_piece = taught.provenance.get("T_base_piece")
    piece = TrapeziumPiece() if T_piece is not None else None
    pin = taught.provenance.get("operator", {}).get("pin_length_m", 0.0)

    tips = (taught.poses() @ make_pose(t=[0.0, 0.0, pin]))[:, :3, 3]
    first = taught.poses()[0][:3, 3]
    return overview_image(world, piece, None if T_piece is None else np.asarray(T_piece), tips, pin=(first, tips[0]))
