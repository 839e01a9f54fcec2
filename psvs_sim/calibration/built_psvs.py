"""Calibration of a built PSVS from its own views: the general two-view model, and whether
the paper's equations still serve.

* ``cv2.calibrateCamera`` per view with the lens distortion (k1, k2, p1, p2; k3 fixed,
  see :mod:`psvs_sim.calibration.zhang`): each virtual camera gets its own K and
  distortion, since the plate's refraction makes the two views differ. The sensor's tilt
  is not fitted: over a 22-degree field OpenCV's tilted model cannot be told from the
  principal point and the distortion (fitted on views of the drawing, tau_x came out at
  17 mrad), which absorb it;
* ``cv2.stereoCalibrate`` with those intrinsics fixed: the right virtual camera's pose in
  the left one (the relative rotation the mirror tilts make, the baseline, and the plate's
  offsets of the right centre, ``plate_offsets_m``);
* the result is a :class:`psvs_sim.perception.two_view.CalibratedPSVS` (camera frame: the
  drawing's pose of the left virtual camera), and the paper's model of the same
  calibration (:func:`paper_model`: one K, the measured baseline). The calibration says the
  PSVS is ideal when, over the working volume, the two models reconstruct the same points
  within ``IDEAL_AGREEMENT`` of their depth: then perception may use the paper's
  equations, otherwise the general model.

Views come from rendered images (:func:`calibrate_built_psvs`, the arm or a mocap flange
moving the PSVS in front of a chessboard, as :mod:`psvs_sim.calibration.bench`) or from
corner pixels (:func:`projected_views`: the exact projection of the board's corners plus
the corner detector's noise, for fast tests and sweeps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.calibration.bench import CalibrationBench
from psvs_sim.calibration.hand_eye import HandEyeResult, calibrate_hand_eye
from psvs_sim.calibration.targets import Chessboard
from psvs_sim.calibration.zhang import Aim, StereoCalibration, ViewSet, calibrate_stereo, collect_views, view_plan
from psvs_sim.geometry import make_pose, rpy_to_matrix, theta_u, transform_points
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.projection import project_exact
from psvs_sim.optics.reconstruction import reconstruct
from psvs_sim.perception.stereo import triangulate
from psvs_sim.perception.two_view import CalibratedPSVS
from psvs_sim.sensor import lens_remap
from psvs_sim.sensor.psvs_rig import add_psvs, camera_name, view_pinhole

#: The two models agree (the paper's equations serve) when their reconstructions of the
#: working volume differ by less than this fraction of the depth: 0.3 %, three times the
#: drawing's own plate model error (0.09 % at 1.3 m, see the README's Optics). Measured
#: on 150 projected views: the drawing 0.09-0.10 %, the realistic PSVS 1.6 %.
IDEAL_AGREEMENT = 3e-3
#: The working volume of the agreement test: depths (m) and the image fraction covered.
AGREEMENT_DEPTHS_M = (0.5, 0.7, 0.9, 1.1, 1.3)
#: Corner noise of the rendered, multisampled chessboard views (px, measured in
#: :mod:`psvs_sim.calibration.bench`: 0.05 px).
CORNER_NOISE_PX = 0.05
#: The board for a built PSVS: 10 x 7 inner corners of 15 mm (155 x 110 mm with its
#: margin), larger than the drawing's calibration board, so that close views reach the
#: image's edges where the distortion shows. With 150 views it calibrates the realistic
#: PSVS's depth to 0.04 mm over 0.5-1.3 m, where the 8 x 6 board of 12 mm with 90 views
#: left 0.6-1.4 mm (projected corners with 0.05 px noise).
BUILT_BOARD = Chessboard(cols=10, rows=7, square_m=0.015, margin_m=0.010)
BUILT_VIEWS = 150


@dataclass
class BuiltCalibration:
    general: CalibratedPSVS
    paper: PSVSConfig  # the paper's model of the same calibration
    ideal: bool  # the paper's equations reconstruct like the general model (IDEAL_AGREEMENT)
    agreement: float  # largest |general - paper| / depth over the working volume
    stereo: StereoCalibration
    hand_eye: HandEyeResult | None = None  # rendered calibrations on a flange: the mounting

    @property
    def model(self):
        """What perception should use: the paper's PSVSConfig when ideal, else the general model."""
        return self.paper if self.ideal else self.general

    def report(self) -> dict:
        s = self.stereo
        he = {} if self.hand_eye is None else {"hand_eye_method": self.hand_eye.method, "board_scatter_mm": self.hand_eye.board_scatter_mm,
                                              "board_scatter_deg": self.hand_eye.board_scatter_deg}
        return {**he, "model": "paper" if self.ideal else "general", "agreement_rel": self.agreement,
                "ideal_agreement_rel": IDEAL_AGREEMENT, "n_views_left": s.n_views_left, "n_views_right": s.n_views_right,
                "n_views_stereo": s.n_views, "n_views_rejected": s.n_rejected, "rms_left_px": s.rms_left_px,
                "rms_right_px": s.rms_right_px, "rms_stereo_px": s.rms_stereo_px,
                "relative_rotation_mrad": (theta_u(self.general.T_left_right[:3, :3]) * 1e3).tolist(),
                "plate_offsets_mm": (plate_offsets_m(self.general) * 1e3).tolist()}


def paper_model(design: PSVSConfig, general: CalibratedPSVS) -> PSVSConfig:
    """The paper's model of a calibration: the drawing with the left view's mean focal
    length and principal point, and the baseline b that puts the right centre at the
    measured X distance (b + m in case 1, b + m + l in case 2)."""
    K = general.K_left
    plate_dx = design.effective_baseline_m - design.baseline_m
    return design.replace(focal_length_m=0.5 * (K[0, 0] + K[1, 1]) * design.pixel_pitch_m,
                          principal_point_px=(float(K[0, 2]), float(K[1, 2])),
                          baseline_m=float(general.T_left_right[0, 3]) - plate_dx)


def plate_offsets_m(general: CalibratedPSVS) -> np.ndarray:
    """The right centre's offset from where the drawing's mirrors alone put it, in the left
    camera's frame: the plate's (dx, dy, dz) (= (m, 0, l) of the "eq11" model, the fitted
    convergence point of "fit"), plus whatever the mirror position errors add."""
    d = general.design
    mirrors_only = d.right_translation_m - d.left_translation_m
    return general.T_left_right[:3, 3] - mirrors_only


def agreement(general: CalibratedPSVS, paper: PSVSConfig) -> float:
    """Largest 3-D difference, as a fraction of the depth, between the two models'
    reconstructions of a 7 x 5 grid of points at ``AGREEMENT_DEPTHS_M`` seen by both."""
    worst = 0.0
    for z in AGREEMENT_DEPTHS_M:
        xs, ys = np.meshgrid(np.linspace(-0.25, 0.25, 7) * z, np.linspace(-0.2, 0.2, 5) * z)
        P = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])
        uv = general.project(P)
        W, H = general.width_px, general.height_px
        ok = ((uv >= -0.5) & (uv <= np.array([W - 0.5, H - 0.5]))).all(axis=2).all(axis=0) & (uv[0, :, 0] > uv[1, :, 0])
        if not ok.any():
            continue
        got_general = triangulate(general, uv[0, ok], uv[1, ok])
        got_paper = reconstruct(paper, uv[0, ok], uv[1, ok])
        worst = max(worst, float((np.linalg.norm(got_general - got_paper, axis=1) / z).max()))
    return worst


def calibrate_from_views(views: ViewSet, design: PSVSConfig) -> BuiltCalibration:
    """The general model and the paper's from corner views of both virtual cameras."""
    s = calibrate_stereo(views, shared_intrinsics=False, fit_distortion=True)
    T_cam_left = design.virtual_camera_poses()["left"]
    general = CalibratedPSVS(design, s.K_left, s.dist_left, s.K_right, s.dist_right, T_cam_left, T_cam_left @ s.T_left_right)
    paper = paper_model(design, general)
    a = agreement(general, paper)
    return BuiltCalibration(general, paper, a < IDEAL_AGREEMENT, a, s)


def calibrate_built_psvs(truth: PSVSConfig, n_views: int = BUILT_VIEWS, seed: int = 0, board: Chessboard = BUILT_BOARD,
                         robot: str | None = None, effects=None, progress: bool = True) -> BuiltCalibration:
    """Calibrate the simulated built PSVS ``truth`` from its rendered views (each virtual
    camera rendered alone, through its lens remap, with the sensor ``effects``): the arm
    (``robot``) or a mocap flange (None) moves it in front of the board along a plan aimed
    by the drawing's mounting (close views of each virtual camera, farther ones of both);
    the flange poses and the left view's board poses give the hand-eye transform, which
    becomes both models' ``T_flange_cam``."""
    def add_sensor(body):
        add_psvs(body, truth)
        return camera_name("psvs", "left"), camera_name("psvs", "right")

    optics = None
    if truth.has_lens_model:
        maps = [lens_remap.remap_maps(truth, view_pinhole(truth, v)[0]) for v in ("left", "right")]
        optics = [lambda image, m=m: lens_remap.apply(image, m) for m in maps]
    nominal = truth.nominal()
    poses = nominal.virtual_camera_poses()
    T_fc = nominal.T_flange_cam
    mid = make_pose(t=0.5 * (poses["left"][:3, 3] + poses["right"][:3, 3]))
    aims = [Aim(T_fc @ poses["left"], (0.35, 0.55)), Aim(T_fc @ poses["right"], (0.35, 0.55)),
            Aim(T_fc @ mid, (0.65, 0.85)), Aim(T_fc @ mid, (0.65, 0.85))]
    bench = CalibrationBench(add_sensor, truth.width_px, truth.height_px, board, robot, effects=effects, seed=seed, optics=optics)
    try:
        plan = view_plan(n_views, bench.T_world_board, board, aims, np.random.default_rng(seed))
        views = collect_views(bench.render_pair, plan, board, (truth.width_px, truth.height_px), progress)
    finally:
        bench.close()
    cal = calibrate_from_views(views, nominal)
    he = calibrate_hand_eye([views.T_base_flange[i] for i in cal.stereo.left_views], cal.stereo.T_left_board)
    T_flange_cam = he.T_flange_cam @ np.linalg.inv(poses["left"])
    g = cal.general
    general = CalibratedPSVS(nominal.replace(T_flange_cam=T_flange_cam), g.K_left, g.dist_left, g.K_right, g.dist_right,
                             g.T_cam_left, g.T_cam_right)
    return BuiltCalibration(general, cal.paper.replace(T_flange_cam=T_flange_cam), cal.ideal, cal.agreement, cal.stereo, he)


def board_poses(config: PSVSConfig, board: Chessboard, n: int, rng: np.random.Generator,
                distance_m=(0.4, 0.7), max_tilt_deg: float = 35.0) -> list[np.ndarray]:
    """``n`` board poses ``T_cam_board`` facing the PSVS: aimed in turn along the left
    view's axis, the right view's, and between them (farther, so that both views see it),
    tilted up to ``max_tilt_deg`` and rolled up to 20 deg."""
    poses_v = config.nominal().virtual_camera_poses()
    aims = [poses_v["left"][:3, 3], poses_v["right"][:3, 3], 0.5 * (poses_v["left"][:3, 3] + poses_v["right"][:3, 3])]
    out = []
    for k in range(n):
        origin = aims[k % 3]
        lo, hi = distance_m if k % 3 < 2 else (distance_m[1], distance_m[1] + 0.2)
        tx, ty = np.radians(rng.uniform(-max_tilt_deg, max_tilt_deg, 2))
        R = rpy_to_matrix(tx, ty, np.radians(rng.uniform(-20.0, 20.0)))
        centre = origin + np.array([0.0, 0.0, rng.uniform(lo, hi)])
        out.append(make_pose(R, centre - R @ board.centre))
    return out


def projected_views(config: PSVSConfig, board: Chessboard, n: int, seed: int = 0,
                    noise_px: float = CORNER_NOISE_PX) -> ViewSet:
    """The corners a detector finds in ``n`` views of the board by the PSVS ``config``
    (each view rendered alone, as in the lab one covers a mirror at a time): the exact
    projection plus Gaussian noise of ``noise_px``; a view is None unless every corner is
    on its sensor."""
    rng = np.random.default_rng(seed)
    views = ViewSet(board, (config.width_px, config.height_px))
    obj = board.object_points().astype(float)
    for T in board_poses(config, board, n, rng):
        pr = project_exact(config, transform_points(T, obj))
        for v, out in ((0, views.uv_left), (1, views.uv_right)):
            ok = pr.visible[v].all()
            out.append((pr.uv[v] + rng.normal(0.0, noise_px, pr.uv[v].shape)).astype(np.float32) if ok else None)
        views.T_base_flange.append(np.eye(4))
    return views


def recovery(truth: PSVSConfig, cal: BuiltCalibration) -> list[dict]:
    """Each calibrated quantity against its true value in the simulation: the lens
    (distortion of the left view, which no plate crosses), the focal lengths and
    principal points, the relative rotation of the views (from the mirror and splitter
    tilts), the relative translation (baseline, mirror positions and the plate's offsets).
    Rows: quantity, unit, true, estimated, error."""
    g = cal.general
    K_r, T_r = view_pinhole(truth, "right")
    T_l = truth.virtual_camera_poses()["left"]
    T_lr = np.linalg.inv(T_l) @ T_r
    rows = []

    def add(name, unit, true, est):
        rows.append({"quantity": name, "unit": unit, "true": float(true), "estimated": float(est), "error": float(est - true)})

    for k, name in enumerate(("k1", "k2", "p1", "p2")):
        add(f"lens {name}", "1", truth.lens_distortion[k], g.dist_left[k])
    for view, K_true, K_est in (("left", truth.K, g.K_left), ("right", K_r, g.K_right)):
        add(f"{view} fx", "px", K_true[0, 0], K_est[0, 0])
        add(f"{view} fy", "px", K_true[1, 1], K_est[1, 1])
        add(f"{view} cx", "px", K_true[0, 2], K_est[0, 2])
        add(f"{view} cy", "px", K_true[1, 2], K_est[1, 2])
    for axis, t, e in zip("xyz", theta_u(T_lr[:3, :3]), theta_u(g.T_left_right[:3, :3])):
        add(f"relative rotation {axis}", "mrad", t * 1e3, e * 1e3)
    for axis, t, e in zip("xyz", T_lr[:3, 3], g.T_left_right[:3, 3]):
        add(f"relative translation {axis}", "mm", t * 1e3, e * 1e3)
    return rows
