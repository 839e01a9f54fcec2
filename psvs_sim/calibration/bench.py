"""End-to-end calibration of a simulated sensor -- the PSVS, or the two-camera rig of
:mod:`psvs_sim.experiments.stereo.calibrate` -- from its own rendered images: chessboard
views moved around by a mocap flange, Zhang's method, ``stereoCalibrate``, hand-eye; the
result is a calibrated configuration of the sensor's own type, which the reconstruction
code uses in place of the truth.

The arm (PUMA 761 by default) carries the sensor on ``psvs_mount`` and reaches each
planned view by inverse kinematics; the flange poses it reports and the board views feed
the hand-eye calibration. ``robot=None`` replaces the arm by a mocap flange.

PSVS: its two virtual cameras are one real camera, so they share one K
(``shared_intrinsics``); their relative pose is a pure translation by construction. The
calibrated config keeps the plate's known parameters (thickness, index: from the data
sheet) and takes the baseline b from the measured X distance of the virtual centres
(b + m in case 1, b + m + l in case 2), f and the principal point from the pooled Zhang
fit, and ``T_flange_cam`` from hand-eye of the left virtual camera shifted back to the
real camera's centre O (``T_cam_left`` of the calibrated config).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from psvs_sim.calibration.hand_eye import HandEyeResult, calibrate_hand_eye
from psvs_sim.calibration.targets import Chessboard, add_chessboard
from psvs_sim.calibration.zhang import Aim, StereoCalibration, ViewSet, calibrate_stereo, collect_views, view_plan
from psvs_sim.geometry import invert_pose, make_pose, rotation_angle
from psvs_sim.progress import note
from psvs_sim.robot import Kinematics, load_spec, solve_ik
from psvs_sim.sensor.effects import apply_effects
from psvs_sim.sensor.mujoco_camera import make_lean, scene_option, set_mocap_pose
from psvs_sim.sensor.psvs_rig import add_psvs, camera_name

DEFAULT_ROBOT = "puma761"
#: Arm pose of the calibration (and of the rig's shutter-offset experiment): PUMA 761 with
#: the wrist bent so that the flange (and the sensor) looks horizontally along the base's +x.
ARM_Q0 = (0.0, 0.0, 0.0, 0.0, -np.pi / 2, 0.0)

#: Default board: 8 x 6 inner corners of 12 mm (128 x 104 mm with its margin) -- small
#: enough that both cameras 100 mm apart see it whole at 0.4-0.6 m.
DEFAULT_BOARD = Chessboard(cols=8, rows=6, square_m=0.012, margin_m=0.010)
#: Where the board stands in the world (base frame): 0.8 m ahead of the robot at 0.4 m
#: height, printed face toward the robot (board +z along world +y).
T_WORLD_BOARD = make_pose(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]), [0.0, 0.8, 0.4])
CLOSE_M = (0.4, 0.6)
STEREO_M = (0.6, 0.8)


@dataclass
class CalibrationRun:
    stereo: StereoCalibration
    hand_eye: HandEyeResult
    n_views_planned: int


class CalibrationBench:
    """A lean world with the sensor on the flange and a fixed chessboard.

    With ``robot`` (default the PUMA 761) the sensor rides the arm's ``psvs_mount`` and each
    planned flange pose is reached by inverse kinematics (poses out of reach are skipped, as
    an operator would); the board stands ``board_distance_m`` in front of the flange at the
    arm pose ``q0``. With ``robot=None`` a mocap body stands in for the flange and the board
    is at ``T_WORLD_BOARD``. ``add_sensor(body) -> (left camera name, right camera name)``;
    ``optics``: per camera, a function applied to its render before the sensor effects (a
    built PSVS's lens remap), or None."""

    def __init__(self, add_sensor: Callable[[mujoco.MjsBody], tuple[str, str]], width: int, height: int,
                 board: Chessboard = DEFAULT_BOARD, robot: str | None = DEFAULT_ROBOT, q0=ARM_Q0,
                 board_distance_m: float = 0.7, antialias: bool = True, effects=None, seed: int = 0, optics=None):
        if robot is None:
            spec = mujoco.MjSpec()
            mount = spec.worldbody.add_body()
            mount.name = "mount"
            mount.mocap = True
            self.kin, T_world_board = None, T_WORLD_BOARD
        else:
            spec = load_spec(robot)
            mount = spec.body("psvs_mount")
            self.kin, self.q = Kinematics(robot), np.array(q0, float)
            T0 = self.kin.forward(self.q, "flange")
            T_world_board = make_pose(T0[:3, :3], T0[:3, 3] + T0[:3, 2] * board_distance_m - T0[:3, :3] @ board.centre)
        make_lean(spec, width, height)
        # Multisampling makes the board's edges grey-level (like a real sensor's pixel
        # integration): corner errors drop from 0.2 to 0.05 px. Offline, so worth the cost.
        spec.visual.quality.offsamples = 8 if antialias else 0
        spec.visual.map.zfar = 200.0  # relative to the (small) extent of a bench
        self.cameras = add_sensor(mount)
        add_chessboard(spec, board)
        self.board, self.T_world_board = board, np.array(T_world_board, float)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        set_mocap_pose(self.model, self.data, "chessboard", self.T_world_board)
        self.size = (width, height)
        self._renderer = mujoco.Renderer(self.model, height, width)
        self._option = scene_option()
        self.effects = effects
        self.optics = optics
        self._rng = np.random.default_rng(seed)

    def close(self) -> None:
        self._renderer.close()

    def move_to(self, T_world_flange: np.ndarray) -> np.ndarray | None:
        """Put the flange at ``T_world_flange``; returns the flange pose the arm reports, or
        None when the arm cannot reach it."""
        if self.kin is None:
            set_mocap_pose(self.model, self.data, "mount", T_world_flange)
            mujoco.mj_forward(self.model, self.data)
            return np.array(T_world_flange, float)
        ik = solve_ik(self.kin, T_world_flange, "flange", q0=self.q, restarts=3)
        if not ik.success:
            return None
        self.q = ik.q
        self.data.qpos[:] = ik.q
        mujoco.mj_forward(self.model, self.data)
        return self.kin.forward(ik.q, "flange")

    def render_pair(self, T_world_flange: np.ndarray):
        """(left, right, reported flange pose), or None when the pose is out of reach."""
        T = self.move_to(T_world_flange)
        if T is None:
            return None
        out = []
        for k, name in enumerate(self.cameras):
            self._renderer.update_scene(self.data, name, scene_option=self._option)
            image = self._renderer.render()
            out.append(apply_effects(image if self.optics is None else self.optics[k](image), self.effects, self._rng))
        return out[0], out[1], T

    def run(self, n_views: int, aims, shared_intrinsics: bool, rng: np.random.Generator, progress: bool = True) -> CalibrationRun:
        poses = view_plan(n_views, self.T_world_board, self.board, aims, rng)
        views: ViewSet = collect_views(self.render_pair, poses, self.board, self.size, progress)
        stereo = calibrate_stereo(views, shared_intrinsics)
        he = calibrate_hand_eye([views.T_base_flange[i] for i in stereo.left_views], stereo.T_left_board)
        note("calibration", f"calibrated from {stereo.n_views_left}/{stereo.n_views_right} views (left/right), "
                            f"{stereo.n_views} stereo views; {len(views.uv_left)} of {n_views} planned poses reached; "
                            f"reprojection RMS {stereo.rms_stereo_px:.3f} px", enabled=progress)
        return CalibrationRun(stereo, he, n_views)


def calibrate_psvs(truth, n_views: int = 90, seed: int = 0, board: Chessboard = DEFAULT_BOARD, progress: bool = True,
                   effects=None, robot: str | None = DEFAULT_ROBOT):
    """Calibrate the simulated PSVS ``truth`` (a ``PSVSConfig``) from its separately rendered
    views (with sensor ``effects``, or clean); returns (calibrated PSVSConfig, CalibrationRun)."""
    def add_sensor(body):
        add_psvs(body, truth)
        return camera_name("psvs", "left"), camera_name("psvs", "right")

    bench = CalibrationBench(add_sensor, truth.width_px, truth.height_px, board, robot, effects=effects, seed=seed)
    try:
        poses = truth.virtual_camera_poses()
        aims = board_aims(truth.T_flange_cam @ poses["left"], truth.T_flange_cam @ poses["right"],
                     truth.T_flange_cam @ make_pose(t=(poses["left"][:3, 3] + poses["right"][:3, 3]) / 2))
        run = bench.run(n_views, aims, True, np.random.default_rng(seed), progress=progress)
    finally:
        bench.close()
    return psvs_from_calibration(truth, run), run


def board_aims(T_left, T_right, T_centre) -> list[Aim]:
    # Close views (0.4-0.6 m) fill one camera's image; from the centre, 0.6-0.8 m away, the
    # board is whole in both images (views for stereoCalibrate).
    return [Aim(T_left, CLOSE_M), Aim(T_right, CLOSE_M), Aim(T_centre, STEREO_M), Aim(T_centre, STEREO_M)]


def psvs_from_calibration(nominal, run: CalibrationRun):
    """The calibrated ``PSVSConfig``: ``nominal`` with f, principal point, b and T_flange_cam
    replaced by the measured ones (see the module docstring)."""
    K = run.stereo.K_left
    f_px = 0.5 * (K[0, 0] + K[1, 1])
    plate_dx = nominal.effective_baseline_m - nominal.baseline_m
    b = float(run.stereo.T_left_right[0, 3]) - plate_dx
    cal = nominal.replace(focal_length_m=f_px * nominal.pixel_pitch_m, principal_point_px=(float(K[0, 2]), float(K[1, 2])),
                          baseline_m=b)
    T_flange_cam = run.hand_eye.T_flange_cam @ invert_pose(cal.virtual_camera_poses()["left"])
    return cal.replace(T_flange_cam=T_flange_cam)


def relative_rotation_deg(run: CalibrationRun) -> float:
    """Measured rotation between the two cameras (zero by construction for the PSVS)."""
    return float(np.degrees(rotation_angle(run.stereo.T_left_right[:3, :3])))


def calibration_report(run: CalibrationRun) -> dict:
    """The facts of a calibration run, the ``report`` of its calibration file."""
    s, he = run.stereo, run.hand_eye
    return {
        "n_views_planned": run.n_views_planned,
        "n_views_left": s.n_views_left, "n_views_right": s.n_views_right, "n_views_stereo": s.n_views,
        "n_views_hand_eye": he.n_poses, "n_views_rejected": s.n_rejected, "shared_intrinsics": s.shared_intrinsics,
        "rms_left_px": s.rms_left_px, "rms_right_px": s.rms_right_px, "rms_stereo_px": s.rms_stereo_px,
        "relative_rotation_deg": relative_rotation_deg(run),
        "hand_eye_method": he.method, "board_scatter_mm": he.board_scatter_mm, "board_scatter_deg": he.board_scatter_deg,
    }
