"""The replay of a path file and its report: ``tracked.csv``, ``replay.json``, the
scenario and Fig. 17 (recorded and tracked path)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from psvs_sim.fileio import atomic_write_csv, atomic_write_figure, write_json_document
from psvs_sim.geometry import pose_to_state
from psvs_sim.pathfile import load_path
from psvs_sim.progress import note
from psvs_sim.teach.replay import pose_errors_mm_deg, run_replay
from psvs_sim.teach.replay_plan import plan_replay, replay_scenario, replay_setup

REPLAY_SCHEMA = "psvs_sim.replay_summary"
REPLAY_VERSION = 1
REPLAY_UNITS = {"length": "mm", "angle": "deg", "time": "s", "ratios": "peak |value| / limit"}
TRACK_COLUMNS = (["t_s"] + [f"{k}_mm" for k in "xyz"] + [f"th{k}_deg" for k in "xyz"]
                 + [f"ref_{k}_mm" for k in "xyz"] + [f"ref_th{k}_deg" for k in "xyz"]
                 + ["position_error_mm", "orientation_error_deg"])


def fig17(taught_tool: np.ndarray, tracked: np.ndarray, title: str):
    """Fig. 17: the recorded path as crosses (one every ten cycles), the tracked path as a line (mm, 3-D)."""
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
    t0 = time.perf_counter()
    taught = load_path(path)
    note("replay", f"read {len(taught)} samples ({taught.t_s[-1] - taught.t_s[0]:.1f} s) from {path} "
         f"in {time.perf_counter() - t0:.2f} s", progress)
    kin, world, T_flange_tool, T_tob_tool, q_seed = replay_setup(taught, tool, tool_length_m, scenario)
    t0 = time.perf_counter()
    plan = plan_replay(taught, kin, T_flange_tool, T_tob_tool, q_seed, speed=speed, progress=progress)
    plan_s = time.perf_counter() - t0
    note("replay", f"{len(taught)} samples -> {len(plan.tau_s)} cycles of {plan.cycle_s * 1000:.0f} ms, "
         f"speed {speed:g}, tool {tool}, planned in {plan_s:.2f} s", progress)
    res = run_replay(plan, world, kin, progress=progress)
    s = res.summary
    s["record_cycle_s"] = taught.record_cycle_s
    s["tool"] = tool
    s["planning_time_s"] = plan_s
    s["path_file"] = str(path)
    out = Path(out)
    pos, ang = pose_errors_mm_deg(res.tracked_tool, plan.tool_targets)
    rows = [[float(t), *pose_to_state(a), *pose_to_state(b), float(p), float(g)]
            for t, a, b, p, g in zip(plan.tau_s, res.tracked_tool, plan.tool_targets, pos, ang)]
    written = {"csv": atomic_write_csv(out / "tracked.csv", TRACK_COLUMNS, rows)}
    written["scenario"] = replay_scenario(taught, scenario).save(out / "scenario.json")
    written["summary"] = write_json_document(out / "replay.json", REPLAY_SCHEMA, REPLAY_VERSION, REPLAY_UNITS, s)
    title = (f"Fig. 17: recorded (x) and tracked (line) path, {tool} tool\n"
             f"RMS {s['rms_error_mm']:.3f} mm, max {s['max_error_mm']:.3f} mm, replay cycle {plan.cycle_s * 1000:.0f} ms")
    written["figure"] = atomic_write_figure(out / "fig17.png", fig17(plan.recorded_tool, res.tracked_tool, title))
    return s, written
