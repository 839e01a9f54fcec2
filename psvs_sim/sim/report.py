"""Files of a servo run: Fig. 14 images, Figs. 15-16 plots, the CSV log and ``summary.json``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from psvs_sim.fileio import atomic_write_csv, atomic_write_figure, atomic_write_png, write_json_document
from psvs_sim.sim.servo import LOG_COLUMNS

SUMMARY_SCHEMA = "psvs_sim.servo_summary"
SUMMARY_VERSION = 1
SUMMARY_UNITS = {
    "convergence_time_s": "s",
    "sim_time_s": "s",
    "wall_time_s": "s",
    "final_position_error_mm": "mm",
    "final_orientation_error_deg": "deg",
    "final_state": "x, y, z mm; thx, thy, thz deg (flange in the base frame)",
    "max_joint_velocity_ratio": "peak |qd| / velocity limit",
    "max_joint_acceleration_ratio": "peak |qdd| / acceleration limit",
    "T_flange_cam": "m",
    "T_base_tob": "m",
}


def _figure(nrows: int):
    fig = Figure(figsize=(7.0, 2.3 * nrows))
    return fig, [fig.add_subplot(nrows, 1, i + 1) for i in range(nrows)]


def write_outputs(run, out: Path) -> dict[str, Path]:
    """Write every file of ``run`` (a :class:`psvs_sim.sim.servo.ServoRun`) into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, image in (("fig14_initial.png", run.initial_image), ("fig14_final.png", run.final_image)):
        if image is not None:
            paths[name] = atomic_write_png(out / name, image)
    n = np.arange(len(run.rows))

    fig, axes = _figure(3)
    for ax, a in zip(axes, "xyz"):
        ax.plot(n, run.column(f"{a}_mm"), lw=1.2)
        ax.set_ylabel(f"{a.upper()} (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_title("Fig. 15: end-effector translation (base frame)")
    axes[-1].set_xlabel("sample (28 ms control cycles)")
    paths["fig15_translation.png"] = atomic_write_figure(out / "fig15_translation.png", fig)

    fig, axes = _figure(2)
    for a in "xyz":
        axes[0].plot(n, run.column(f"v{a}_mm_s"), lw=1.2, label=f"v{a}")
        axes[1].plot(n, run.column(f"w{a}_deg_s"), lw=1.2, label=f"w{a}")
    axes[0].set_ylabel("translation (mm/s)")
    axes[1].set_ylabel("rotation (deg/s)")
    axes[0].set_title("Fig. 16: end-effector velocities (base frame)")
    axes[1].set_xlabel("sample (28 ms control cycles)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    paths["fig16_velocity.png"] = atomic_write_figure(out / "fig16_velocity.png", fig)

    paths["run.csv"] = atomic_write_csv(out / "run.csv", list(LOG_COLUMNS), run.rows)
    paths["summary.json"] = write_json_document(out / "summary.json", SUMMARY_SCHEMA, SUMMARY_VERSION, SUMMARY_UNITS,
                                                run.summary)
    return paths
