"""Seed 002's synchronisation point, measured on the arm: a rig swept sideways with its
shutters ``dt`` apart sees the target from two instants, so its effective baseline is b + v dt.

With the flange moving at speed v along the rig's +X, the left camera exposes at t and the
right one at t + dt from a centre moved by dx = v dt: the disparity becomes f (b + dx) / Z
and eq. (1) returns Z b / (b + dx). The depth error -Z dx / (b + dx) grows with the offset
and the speed and vanishes for a synchronised pair (dt = 0) at any speed -- the analytic
prediction the rendered measurement is checked against.
"""

from __future__ import annotations


import numpy as np
from matplotlib.figure import Figure

from psvs_sim.calibration.bench import ARM_Q0
from psvs_sim.experiments.stereo.point_bench import PointBench
from psvs_sim.experiments.stereo.reconstruct import reconstruct
from psvs_sim.experiments.stereo.rig import StereoRigConfig
from psvs_sim.progress import Progress
from psvs_sim.robot import Kinematics
from psvs_sim.validation import finite_vector, positive

SPEEDS_MPS = (0.1, 0.25, 0.5)
OFFSETS_S = (0.0, 0.002, 0.005, 0.010, 0.020)


def predicted_depth_error_m(depth_m: float, baseline_m: float, speed_mps: float, offset_s: float) -> float:
    """Depth error of a rig moving along its baseline with shutter offset ``offset_s``."""
    dx = speed_mps * offset_s
    return -depth_m * dx / (baseline_m + dx)


def shutter_offset_experiment(rig: StereoRigConfig, depth_m: float = 1.0, speeds_mps=SPEEDS_MPS, offsets_s=OFFSETS_S,
                                  robot: str = "puma761", q0=ARM_Q0, progress: bool = False) -> list[dict]:
    """The rig on the arm's ``psvs_mount``; the arm sweeps the rig sideways (along the rig's +X)
    at each speed, with the joint rates qd = J^-1 (v, 0) of Pinocchio's Jacobian at ``q0``.
    The right camera exposes ``dt`` after the left one: the world is advanced by moving the
    joints along their motion (q0 + qd dt) and MuJoCo's forward kinematics.

    Two predictions: the straight-line formula -Z v dt / (b + v dt), and an exact one that
    projects the disc from the two cameras' true poses at their exposure instants (the
    joint motion is a straight line only to first order) and reconstructs it with the
    static rig model."""
    Z = positive(depth_m, "depth_m")
    q0 = finite_vector(q0, "q0")
    J = Kinematics(robot).jacobian(q0, "flange")
    rows = []
    speeds, offsets = finite_vector(speeds_mps, "speeds_mps"), finite_vector(offsets_s, "offsets_s")
    with PointBench(rig, Z, robot=robot) as bench, \
            Progress("unsync (arm)", len(speeds) * len(offsets), unit="exposures", enabled=progress) as bar:
        bench.set_joints(q0)
        x_rig_world = (bench.T_world_flange @ rig.T_flange_rig)[:3, 0]
        p_left = np.array([0.5 * rig.T_left_right[0, 3], 0.0, Z])
        for v in speeds:
            qd = np.linalg.solve(J, np.concatenate([x_rig_world * v, np.zeros(3)]))
            for dt in offsets:
                bench.set_joints(q0)
                bench.place_disc_in_left(p_left)
                p_w = (bench.T_world_flange @ rig.T_flange_left @ np.append(p_left, 1.0))[:3]
                uvL, uvR, cap = bench.measure(dt, lambda step, qd=qd: bench.set_joints(q0 + qd * step))
                z = float(reconstruct(rig, uvL[None], uvR[None])[0, 2])
                pl = (np.linalg.inv(cap.T_world_left) @ np.append(p_w, 1.0))[:3]
                pr = (np.linalg.inv(cap.T_world_right) @ np.append(p_w, 1.0))[:3]
                uv_exact = [(K @ (p / p[2]))[:2][None] for K, p in ((rig.K_left, pl), (rig.K_right, pr))]
                z_exact = float(reconstruct(rig, *uv_exact)[0, 2])
                rows.append({"speed_mps": float(v), "shutter_offset_ms": float(dt * 1e3), "depth_true_mm": Z * 1e3,
                             "depth_measured_mm": z * 1e3, "depth_error_mm": (z - Z) * 1e3,
                             "predicted_error_mm": float(predicted_depth_error_m(Z, rig.baseline_m, v, dt) * 1e3),
                             "exact_error_mm": (z_exact - Z) * 1e3, "joint_rates_dps": np.degrees(qd).tolist()})
                bar.update(text=f"v = {v} m/s, dt = {dt * 1e3:g} ms: depth error {rows[-1]['depth_error_mm']:+.2f} mm")
    return rows


def plot_unsync(rows: list[dict]):
    fig = Figure(figsize=(6, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for v in sorted({r["speed_mps"] for r in rows}):
        sel = [r for r in rows if r["speed_mps"] == v]
        dt = [r["shutter_offset_ms"] for r in sel]
        line, = ax.plot(dt, [r["depth_error_mm"] for r in sel], "o", label=f"rendered, v = {v} m/s")
        ax.plot(dt, [r["predicted_error_mm"] for r in sel], "-", color=line.get_color(), alpha=0.6, label=f"-Z v dt / (b + v dt), v = {v} m/s")
    ax.set_xlabel("shutter offset between the cameras (ms)")
    ax.set_ylabel("depth error (mm)")
    ax.set_title(f"Unsynchronised rig swept sideways by the arm, target at {rows[0]['depth_true_mm']:.0f} mm", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig
