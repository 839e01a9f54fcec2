"""The measurement-accuracy experiment of Section VI-D (Table I, Fig. 13).

The Fig. 12 circle pattern (10 mm circles, 20 mm apart) lies still; the PSVS on the arm's
flange looks straight at it and the arm moves it away 50 mm at a time along the camera
Z axis: 16 positions, 505 to 1255 mm, as Table I (:class:`ArmRig`). Each complex image
gives the depth of the pattern, a circle's diameter and the distance between the centres
of the first and last circles of the middle row (:mod:`psvs_sim.perception.pattern`),
compared with the ground truth of the simulated state (the camera pose from the arm's
joints through the hand-eye transform, the pattern pose from the scene). :class:`BenchRig`
uses the robot-free bench scene's mocap rig instead of the arm.

:func:`run` writes ``accuracy.csv`` and ``accuracy.json`` (one row per position and model)
and ``accuracy.png`` (Fig. 13(a): depth error % against depth; Fig. 13(b): measured and
true centre distances against the calculated depth). With sensor noise each position is
imaged ``repeats`` times: the spread of the measured depth must grow as Z^2 (seed 002:
dZ = Z^2 dd / (f b)); the fit is in ``accuracy.json``.

A built PSVS (non-zero tolerances) is measured with every model of ``models``: its nominal
model (the drawing, the paper's equations) and the model its own calibration gives
(:func:`calibrated_models`: :func:`psvs_sim.calibration.built_psvs.calibrate_built_psvs`,
rendered chessboard views, written to ``calibration.json``); the rows carry a ``model``
column (nominal | calibrated) and ``model_kind`` (the equations used).
"""

from __future__ import annotations


import mujoco
import numpy as np
from matplotlib.figure import Figure

from psvs_sim.calibration import built_psvs
from psvs_sim.calibration.files import load_psvs_calibration, save_psvs_calibration
from psvs_sim.errors import ModelError, UnreachableError
from psvs_sim.fileio import atomic_write_csv, atomic_write_figure, write_json_document
from psvs_sim.geometry import invert_pose, make_pose, matrix_to_quat_wxyz, rot_x, transform_points
from psvs_sim.optics import depth_error
from psvs_sim.perception.pattern import measure_pattern
from psvs_sim.perception.two_view import model_name
from psvs_sim.progress import Progress, note
from psvs_sim.robot import Kinematics, model_path, solve_ik
from psvs_sim.sensor.bench_scene import BenchScene
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.mujoco_camera import make_lean
from psvs_sim.sensor.psvs_rig import add_psvs
from psvs_sim.sensor.target_models import add_circle_pattern
from psvs_sim.targets import CirclePattern

SCHEMA = "psvs_sim.accuracy"
SCHEMA_VERSION = 1
DISTANCES_M = tuple(0.505 + 0.05 * k for k in range(16))
COLUMNS = [
    "model", "model_kind", "distance_mm", "depth_mm", "depth_error_pct", "diameter_mm", "diameter_error_mm",
    "center_distance_mm", "center_distance_error_mm", "depth_error_first_order_mm", "depth_std_mm", "disparity_std_px",
    "depth_std_first_order_mm",
    "circles_paired", "frames",
]


class ArmRig:
    """The arm's scene with the PSVS on the flange and the pattern; positions by IK."""

    name = "arm"

    def __init__(self, config, pattern, robot: str):
        spec = mujoco.MjSpec.from_file(str(model_path(robot, scene=True)))
        make_lean(spec, 2 * config.width_px, config.height_px)
        mount = spec.body("psvs_mount")
        if mount is None:
            raise ModelError(f"the scene of robot {robot!r} has no body 'psvs_mount' for the PSVS")
        add_psvs(mount, config)
        add_circle_pattern(spec, pattern, "pattern")
        self.model = spec.compile()
        # The arm's scene is lit more brightly than the bench: at full brightness the white
        # circles clip in the rendered views, i.e. they would be light sources (see
        # ComplexCamera) and their saturated, blurred images look too large. Half the
        # reflectance keeps the pattern correctly exposed (below full scale), as a
        # measurement image must be.
        mat = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_MATERIAL, "pattern_circle_mat")
        if mat >= 0:
            self.model.mat_rgba[mat, :3] *= 0.5
            self.model.mat_emission[mat] *= 0.5
        self.data = mujoco.MjData(self.model)
        self.config = config
        self.kin = Kinematics(robot)
        self.mount = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "psvs_mount")
        hinges = [j for j in range(self.model.njnt) if self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        self.qadr = [int(self.model.jnt_qposadr[j]) for j in hinges]
        # Camera looking straight down at the pattern on the work surface in front of the
        # robot (camera Z = base -Z, as the paper aligns the camera Z with the base Z axis).
        self.R_world_cam = rot_x(3.141592653589793)
        self.pattern_origin = (0.0, 0.6, -0.9)
        self.T_world_pattern = make_pose(self.R_world_cam, self.pattern_origin)
        mid = int(self.model.body_mocapid[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "pattern")])

        self.data.mocap_pos[mid] = self.T_world_pattern[:3, 3]
        self.data.mocap_quat[mid] = matrix_to_quat_wxyz(self.T_world_pattern[:3, :3])
        self.q = None

    def move_to(self, distance_m: float) -> None:
        p = self.T_world_pattern[:3, 3] - distance_m * self.R_world_cam[:, 2]
        T_world_flange = make_pose(self.R_world_cam, p) @ invert_pose(self.config.T_flange_cam)
        ik = solve_ik(self.kin, T_world_flange, q0=self.q)
        if not ik.success:
            raise UnreachableError(f"the arm cannot hold the PSVS {distance_m * 1000:.0f} mm from the pattern: {ik.message}")
        self.q = ik.q
        self.data.qpos[self.qadr] = ik.q
        mujoco.mj_forward(self.model, self.data)

    def T_cam_pattern(self):
        T_world_flange = make_pose(self.data.xmat[self.mount].reshape(3, 3), self.data.xpos[self.mount])
        return invert_pose(T_world_flange @ self.config.T_flange_cam) @ self.T_world_pattern


class BenchRig:
    """The robot-free bench scene: the pattern moved along the camera axis by its mocap body."""

    name = "bench"

    def __init__(self, config, pattern):
        self.scene = BenchScene(config, pattern=pattern)
        self.scene.park("tob")
        self.model, self.data = self.scene.model, self.scene.data
        self._T = None

    def move_to(self, distance_m: float) -> None:
        self._T = make_pose(t=[0.0, 0.0, distance_m])
        self.scene.place("pattern", self._T)

    def T_cam_pattern(self):
        return self._T


def z2_fit(zp, y):
    """Least squares y = a Z'^2 and the log-log slope of y against Z' (2 for the Z^2 law)."""
    zp, y = np.asarray(zp, float), np.asarray(y, float)
    ok = np.isfinite(y) & (y > 0)
    if ok.sum() < 3:
        return None
    a = float((y[ok] * zp[ok] ** 2).sum() / (zp[ok] ** 4).sum())
    slope = float(np.polyfit(np.log(zp[ok]), np.log(y[ok]), 1)[0])
    resid = y[ok] - a * zp[ok] ** 2
    r2 = float(1 - (resid**2).sum() / ((y[ok] - y[ok].mean()) ** 2).sum()) if ok.sum() > 1 else float("nan")
    return {"a_per_m": a, "loglog_slope": slope, "r2": r2}


def plot(path, all_rows, fits, noise: bool, rig: str):
    fig = Figure(figsize=(16, 4.4))
    ax = fig.add_subplot(1, 3, 1)
    for label in fits:
        sel = [r for r in all_rows if r["model"] == label]
        z = np.array([r["distance_mm"] for r in sel])
        std = np.array([r["depth_std_mm"] for r in sel])
        ax.errorbar(z, [r["depth_error_pct"] for r in sel], yerr=std / z * 100 if noise else None, fmt="o-", capsize=3,
                    label=f"calculated depth error (one frame), {label} model")
    rows = [r for r in all_rows if r["model"] == "nominal"]
    fit = fits["nominal"]
    z = np.array([r["distance_mm"] for r in rows])
    std = np.array([r["depth_std_mm"] for r in rows])
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel("measured (true) depth z [mm]")
    ax.set_ylabel("depth z error [%]")
    ax.set_title(f"Fig. 13(a): depth error, {'default noise' if noise else 'noise-free'} ({rig})")
    ax.legend(fontsize=8)
    ax2 = fig.add_subplot(1, 3, 2)
    depth = np.array([r["depth_mm"] for r in rows])
    ax2.plot(depth, [r["center_distance_mm"] for r in rows], "o", label="calculated (first to last circle)")
    ax2.plot(depth, [r["true_center_distance_mm"] for r in rows], "-", label="measured (true)")
    ax2.set_xlabel("calculated depth z [mm]")
    ax2.set_ylabel("distance between centres [mm]")
    ax2.set_title("Fig. 13(b): measured and calculated distances")
    ax2.legend(fontsize=8)
    ax3 = fig.add_subplot(1, 3, 3)
    for label in fits:
        sel = [r for r in all_rows if r["model"] == label]
        ax3.loglog([r["distance_mm"] for r in sel], np.abs([r["mean_depth_error_mm"] for r in sel]), "s",
                   label=f"|mean depth error| (systematic), {label} model")
    ax3.loglog(z, [r["depth_error_first_order_mm"] for r in rows], "--", label="first order from the centroid sigma")
    if noise:
        ax3.loglog(z, std, "o", label="depth spread over frames")
        ax3.loglog(z, [r["depth_std_first_order_mm"] for r in rows], "-", label="Z'^2 dd / (f b') with the measured dd")
    ax3.set_xlabel("depth z [mm]")
    ax3.set_ylabel("depth error [mm]")
    slope = (fit.get("depth_std_fit") or {}).get("loglog_slope")
    ax3.set_title("Z^2 law" + (f" (spread slope {slope:.2f})" if slope is not None else ""))
    ax3.legend(fontsize=8)
    atomic_write_figure(path, fig)


def position_row(config, ms, pattern, true_depth: float, true_cd: float) -> dict:
    """One position's row from the measurements ``ms`` of its frames with one model."""
    m = ms[0]
    repeats = len(ms)
    depths = np.array([x.depth_m for x in ms])
    disp_std = float(np.std([x.mean_disparity_px for x in ms], ddof=1)) if repeats > 1 else 0.0
    return {
        "model_kind": m.model,
        "distance_mm": true_depth * 1000,
        "depth_mm": m.depth_m * 1000,
        "depth_error_pct": (m.depth_m - true_depth) / true_depth * 100,
        "depth_std_mm": float(np.std(depths, ddof=1)) * 1000 if repeats > 1 else 0.0,
        "disparity_std_px": disp_std,
        # seed 002's first order dZ = Z'^2 dd / (f b') applied to the measured disparity spread
        "depth_std_first_order_mm": float(depth_error(config.nominal(), true_depth, disp_std)) * 1000,
        # ... and to the centroids' own noise estimate (image noise + pixelated edges),
        # averaged over the circles: the expected size of one frame's depth error
        "depth_error_first_order_mm": float(depth_error(config.nominal(), true_depth, np.sqrt(2) * m.centroid_sigma_px))
        / np.sqrt(max(m.n_pairs, 1)) * 1000,
        "mean_depth_error_mm": float(np.mean(depths) - true_depth) * 1000,
        "diameter_mm": m.diameter_m * 1000,
        "diameter_error_mm": (m.diameter_m - pattern.diameter_m) * 1000,
        "center_distance_mm": m.center_distance_m * 1000,
        "center_distance_error_mm": (m.center_distance_m - true_cd) * 1000,
        "true_center_distance_mm": true_cd * 1000,
        "circles_paired": m.n_pairs,
        "frames": repeats,
    }


def z2_fits(rows, half_b: float, repeats: int) -> dict:
    """The Z^2 fits of one model's rows: of its mean depth error and, with repeats, its spread."""
    zp = np.array([r["distance_mm"] / 1000 + half_b for r in rows])
    fit = {"half_baseline_m": half_b,
           "depth_error_fit": z2_fit(zp, np.abs([r["mean_depth_error_mm"] / 1000 for r in rows])),
           "depth_std_fit": None, "std_to_first_order_ratio": None}
    if repeats > 1:
        fit["depth_std_fit"] = z2_fit(zp, [r["depth_std_mm"] / 1000 for r in rows])
        ratio = [r["depth_std_mm"] / r["depth_std_first_order_mm"] for r in rows if r["depth_std_first_order_mm"] > 0]
        fit["std_to_first_order_ratio"] = ratio
        fit["median_std_to_first_order_ratio"] = float(np.median(ratio)) if ratio else None
        note("accuracy", f"depth spread / Z'^2 dd/(f b') = {np.median(ratio):.3f} (median over positions; 1 is the Z^2 law), "
                         f"log-log slope of the spread {fit['depth_std_fit']['loglog_slope']:.2f}")
    return fit


def calibrated_models(config, n_views: int, seed: int, effects, out) -> dict:
    """The built PSVS ``config`` calibrated from ``n_views`` rendered chessboard views, the
    calibration written to ``out / "calibration.json"``: its two models, the drawing's
    (``nominal``) and what the file says (``calibrated``)."""
    note("accuracy", f"calibrating the built PSVS from {n_views} rendered chessboard views")
    cal = built_psvs.calibrate_built_psvs(config, n_views, seed, effects=effects, progress=False)
    path = save_psvs_calibration(out / "calibration.json", cal.model,
                                 {**cal.report(), "recovery": built_psvs.recovery(config, cal)}, paper=cal.paper)
    return {"nominal": config.nominal(), "calibrated": load_psvs_calibration(path, expect=config)}


def run(out, config, models: dict, rig: str, robot: str, effects, noise: bool, repeats: int, seed: int, psvs: str) -> None:
    """The 16 positions imaged by the PSVS ``config`` (``repeats`` frames each, with the
    sensor ``effects``), each measured with every model of ``models`` (label -> model);
    ``rig``: ``"arm"`` (the ``robot`` holds the PSVS) or ``"bench"``; writes the three
    files of the module docstring to ``out``. ``noise``, ``seed`` and ``psvs`` (drawing |
    realistic) are recorded in ``accuracy.json``."""
    # A wide board (a printed sheet on a plate): the two views of the circles then lie on
    # board in both views, away from the floor's grid lines.
    pattern = CirclePattern(board_margin_m=0.12)
    rig = ArmRig(config, pattern, robot) if rig == "arm" else BenchRig(config, pattern)
    centres_pat = pattern.centres()
    mid = pattern.rows // 2
    first, last = mid * pattern.cols, mid * pattern.cols + pattern.cols - 1
    rows, half_b = [], config.baseline_m / 2
    label = f"accuracy [{rig.name}, {'noise' if noise else 'no noise'}]"
    with ComplexCamera(rig.model, config, effects=effects, rng=seed) as cam, \
            Progress(label, len(DISTANCES_M) * len(models), unit="measurements") as bar:
        for dist in DISTANCES_M:
            rig.move_to(dist)
            truth = transform_points(rig.T_cam_pattern(), centres_pat)
            true_depth = float(truth[:, 2].mean())
            true_cd = float(np.linalg.norm(truth[last] - truth[first]))
            images = [cam.render(rig.data).image for _ in range(repeats)]
            for label, model in models.items():
                ms = [measure_pattern(model, image, pattern) for image in images]
                rows.append({"model": label, **position_row(config, ms, pattern, true_depth, true_cd)})
                r = rows[-1]
                bar.update(text=f"{label} model, z = {r['distance_mm']:.1f} mm, depth error {r['depth_error_pct']:+.4f} %, "
                                f"diameter {r['diameter_mm']:.3f} mm, centre distance {r['center_distance_mm']:.3f} mm "
                                f"({r['circles_paired']} circles)")
    fits = {label: z2_fits([r for r in rows if r["model"] == label], half_b, repeats) for label in models}
    atomic_write_csv(out / "accuracy.csv", COLUMNS, [[r[c] for c in COLUMNS] for r in rows])
    write_json_document(
        out / "accuracy.json", SCHEMA, SCHEMA_VERSION,
        {"distance_mm": "mm", "depth_mm": "mm", "depth_error_pct": "%", "depth_std_mm": "mm", "diameter_mm": "mm",
         "diameter_error_mm": "mm", "center_distance_mm": "mm", "center_distance_error_mm": "mm", "a_per_m": "1/m"},
        {"rig": rig.name, "robot": robot if rig.name == "arm" else None, "noise": bool(noise), "repeats": repeats,
         "seed": seed, "pattern": {"diameter_mm": pattern.diameter_m * 1000, "spacing_mm": pattern.spacing_m * 1000,
                                   "rows": pattern.rows, "cols": pattern.cols},
         "psvs": psvs, "config": config.to_dict(), "models": {k: model_name(m) for k, m in models.items()},
         "rows": rows, "z2_law": fits["nominal"], "z2_law_by_model": fits},
    )
    plot(out / "accuracy.png", rows, fits, bool(noise), rig.name)

