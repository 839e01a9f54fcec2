"""Zhang's calibration of a stereo pair from simulated chessboard images (OpenCV).

The procedure a user follows in the lab, on simulated images: fix a chessboard in front of
the robot, move the sensor with the arm (or a mocap stand-in) to many poses around it,
render both images at each pose, detect the corners, then

* ``cv2.calibrateCamera`` per camera (two-camera rig) or once on the views of *both*
  virtual cameras pooled together (PSVS: one real camera, so one set of intrinsics; its
  left and right views are rendered separately here because the complex image of a
  chessboard wider than the baseline superimposes two boards that no corner detector
  can separate -- on the real apparatus one covers a mirror at a time);
* ``cv2.stereoCalibrate`` with the intrinsics fixed, for the pose of the right camera
  in the left one (baseline, relative rotation);
* the per-view board poses of the left camera feed the hand-eye calibration
  (:mod:`psvs_sim.calibration.hand_eye`).

The drawing's simulated cameras are exact pinholes, so the lens distortion is fixed to zero
by default: fitting it would only add variance. A built PSVS's lens distorts:
``fit_distortion=True`` fits k1, k2, p1, p2 with k3 fixed at zero (a 22-degree field
reaches r = 0.25, where k3 r^6 is 2.4e-4 k3: free, k3 wandered to -27 on views of an
undistorted lens and took k2 and the principal point with it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Sequence

import cv2
import numpy as np

from psvs_sim.calibration.targets import Chessboard, detect_chessboard
from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, rpy_to_matrix
from psvs_sim.progress import Progress
from psvs_sim.validation import in_range, int_in_range, pose_matrix

#: Zhang's method needs at least 3 views for 4 intrinsics; we ask for a margin.
MIN_VIEWS = 4

_NO_DISTORTION = cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)


@dataclass
class ViewSet:
    """Corner detections of one calibration run. ``uv_left[i]``/``uv_right[i]`` are (N, 2) or
    None (board not found); ``T_base_flange[i]`` is the arm pose of view i."""

    board: Chessboard
    image_size: tuple[int, int]
    uv_left: list = field(default_factory=list)
    uv_right: list = field(default_factory=list)
    T_base_flange: list = field(default_factory=list)

    def both(self) -> list[int]:
        """Views where the board was found in both images."""
        return [i for i, (a, b) in enumerate(zip(self.uv_left, self.uv_right)) if a is not None and b is not None]


class Aim(NamedTuple):
    """Which camera frame (nominal mounting on the flange) to point at the board, and from how far."""

    T_flange_cam: np.ndarray
    distance_m: tuple[float, float]


def view_plan(n: int, T_world_board: np.ndarray, board: Chessboard, aims: Sequence[Aim], rng: np.random.Generator,
              max_tilt_deg: float = 40.0, max_roll_deg: float = 20.0) -> list[np.ndarray]:
    """``n`` flange poses from which a camera looks at the board centre from varied
    directions (tilts up to ``max_tilt_deg``, roll up to ``max_roll_deg``).

    The aimed camera cycles through ``aims`` (e.g. left camera and right camera close up,
    the sensor's centre from farther away): close, board-filling views of one camera fix
    its intrinsics, views seen by both fix their relative pose. The mountings are
    *nominal*, as an operator aiming the arm would use; the calibration never sees them."""
    n = int_in_range(n, "n_views", 1, 10000)
    in_range(max_tilt_deg, "max_tilt_deg", 0.0, 60.0)
    T_wb = pose_matrix(T_world_board, "T_world_board")
    if not aims:
        raise InvalidInputError("view_plan needs at least one aim")
    aims_inv = [(np.linalg.inv(pose_matrix(a.T_flange_cam, f"aims[{i}].T_flange_cam")), a.distance_m) for i, a in enumerate(aims)]
    centre_w = T_wb[:3, :3] @ board.centre + T_wb[:3, 3]
    poses = []
    for k in range(n):
        T_fs_inv, distance_m = aims_inv[k % len(aims_inv)]
        # Sensor looks along the board's +z (the printed face faces -z), tilted away from it.
        tx, ty = np.radians(rng.uniform(-max_tilt_deg, max_tilt_deg, 2))
        roll = np.radians(rng.uniform(-max_roll_deg, max_roll_deg))
        R_ws = T_wb[:3, :3] @ rpy_to_matrix(tx, ty, roll)
        d = rng.uniform(*distance_m)
        T_ws = make_pose(R_ws, centre_w - R_ws[:, 2] * d)
        poses.append(T_ws @ T_fs_inv)
    return poses


def collect_views(render_pair: Callable[[np.ndarray], tuple | None], flange_poses: Sequence[np.ndarray],
                  board: Chessboard, image_size: tuple[int, int], progress: bool = True) -> ViewSet:
    """At each planned flange pose, ``render_pair(T) -> (left, right, reported T_base_flange)``
    (or None: pose out of reach, skipped); detect the board in both images."""
    views = ViewSet(board, tuple(image_size))
    with Progress("calibration", len(flange_poses), unit="views", enabled=progress) as bar:
        for T in flange_poses:
            shot = render_pair(T)
            if shot is None:
                bar.update(text="pose out of reach, skipped")
                continue
            left, right, T_reported = shot
            views.uv_left.append(detect_chessboard(left, board))
            views.uv_right.append(detect_chessboard(right, board))
            views.T_base_flange.append(np.array(T_reported, float))
            found = " and ".join(side for side, uv in (("left", views.uv_left[-1]), ("right", views.uv_right[-1]))
                                 if uv is not None)
            bar.update(text=f"board found in {found}" if found else "board not found")
    return views


@dataclass
class CameraCalibration:
    K: np.ndarray
    dist: np.ndarray
    rms_px: float
    views: list[int]  # indices (into the list given) of the views used
    T_cam_board: list  # one 4x4 per used view
    n_rejected: int  # detected views dropped as outliers

    @property
    def n_views(self) -> int:
        return len(self.views)


@dataclass
class StereoCalibration:
    K_left: np.ndarray
    K_right: np.ndarray
    T_left_right: np.ndarray  # pose of the right camera in the left camera frame
    rms_left_px: float
    rms_right_px: float
    rms_stereo_px: float
    views_used: list[int]  # views (indices into the ViewSet) used for the relative pose
    left_views: list[int]  # views whose left image fixed the intrinsics
    T_left_board: list  # board pose in the left camera at each of left_views
    shared_intrinsics: bool
    n_views_left: int  # views that fixed each camera's intrinsics (pooled for shared ones)
    n_views_right: int
    n_rejected: int  # detected images dropped as outliers
    dist_left: np.ndarray | None = None  # OpenCV distortion coefficients (zeros unless fitted)
    dist_right: np.ndarray | None = None

    @property
    def n_views(self) -> int:
        return len(self.views_used)


def _require_views(n_found: int, n_total: int, what: str, min_views: int) -> None:
    if n_total == 0 or n_found == 0:
        raise InvalidInputError(f"{what}: the calibration board was never detected ({n_total} views)")
    if n_found < min_views:
        raise InvalidInputError(f"{what}: too few calibration views: the board was found in {n_found} of {n_total}, need at least {min_views}")


#: A view whose reprojection RMS exceeds this many times the median is an outlier (a
#: corner misplaced at a grazing angle): dropped and the calibration repeated once.
OUTLIER_FACTOR = 2.5


def calibrate_camera(uv_list: Sequence[np.ndarray], board: Chessboard, image_size, fit_distortion: bool = False,
                     min_views: int = MIN_VIEWS) -> CameraCalibration:
    """Zhang's method (``cv2.calibrateCameraExtended``) on the detected views (None entries
    skipped), with one round of outlier rejection by per-view reprojection error."""
    found = [i for i, uv in enumerate(uv_list) if uv is not None]
    _require_views(len(found), len(uv_list), "calibrate_camera", min_views)
    flags = cv2.CALIB_FIX_K3 if fit_distortion else _NO_DISTORTION

    def solve(idx):
        obj = [board.object_points()] * len(idx)
        img = [np.asarray(uv_list[i]).reshape(-1, 1, 2).astype(np.float32) for i in idx]
        rms, K, dist, rvecs, tvecs, _, _, per_view = cv2.calibrateCameraExtended(
            obj, img, tuple(image_size), None, None, flags=flags, criteria=_CRITERIA)
        return float(rms), K, dist, rvecs, tvecs, np.ravel(per_view)

    rms, K, dist, rvecs, tvecs, per_view = solve(found)
    keep = [i for i, e in zip(found, per_view) if e <= OUTLIER_FACTOR * np.median(per_view)]
    if len(keep) < len(found) and len(keep) >= min_views:
        rms, K, dist, rvecs, tvecs, _ = solve(keep)
    else:
        keep = found
    return CameraCalibration(K, dist.ravel(), rms, keep, [_pose(r, t) for r, t in zip(rvecs, tvecs)], len(found) - len(keep))


def calibrate_stereo(views: ViewSet, shared_intrinsics: bool, fit_distortion: bool = False,
                     min_views: int = MIN_VIEWS) -> StereoCalibration:
    """Intrinsics (separate, or one set for the PSVS's two virtual cameras) from every view in
    which a camera saw the board, then the right camera's pose in the left one from the views
    where both images were used. ``T_left_board`` holds the left camera's board pose for every
    view whose left image was used (``left_views`` lists them)."""
    n_total = len(views.uv_left)
    if shared_intrinsics:
        pooled = calibrate_camera(views.uv_left + views.uv_right, views.board, views.image_size, fit_distortion, min_views)
        split = [(i, T) for i, T in zip(pooled.views, pooled.T_cam_board) if i < n_total]
        left_views, T_left = [i for i, _ in split], [T for _, T in split]
        right_views = [i - n_total for i in pooled.views if i >= n_total]
        K_left = K_right = pooled.K
        dist_left = dist_right = pooled.dist
        rms_left = rms_right = pooled.rms_px
        n_rejected = pooled.n_rejected
    else:
        left = calibrate_camera(views.uv_left, views.board, views.image_size, fit_distortion, min_views)
        right = calibrate_camera(views.uv_right, views.board, views.image_size, fit_distortion, min_views)
        left_views, T_left, right_views = left.views, left.T_cam_board, right.views
        K_left, K_right, dist_left, dist_right = left.K, right.K, left.dist, right.dist
        rms_left, rms_right = left.rms_px, right.rms_px
        n_rejected = left.n_rejected + right.n_rejected
    used = sorted(set(left_views) & set(right_views))
    _require_views(len(used), n_total, "calibrate_stereo (board in both images)", min_views)
    obj = [views.board.object_points()] * len(used)
    rms, _, _, _, _, R, T, *_ = cv2.stereoCalibrate(
        obj, [views.uv_left[i].reshape(-1, 1, 2).astype(np.float32) for i in used],
        [views.uv_right[i].reshape(-1, 1, 2).astype(np.float32) for i in used],
        K_left, dist_left, K_right, dist_right, tuple(views.image_size), flags=cv2.CALIB_FIX_INTRINSIC, criteria=_CRITERIA)
    T_right_left = make_pose(R, np.ravel(T))  # OpenCV: x_right = R x_left + T
    return StereoCalibration(K_left, K_right, np.linalg.inv(T_right_left), rms_left, rms_right, float(rms), used, left_views,
                             T_left, shared_intrinsics, len(left_views) if not shared_intrinsics else len(pooled.views),
                             len(right_views) if not shared_intrinsics else len(pooled.views), n_rejected,
                             np.ravel(dist_left), np.ravel(dist_right))


def _pose(rvec, tvec) -> np.ndarray:
    return make_pose(cv2.Rodrigues(np.asarray(rvec, float))[0], np.ravel(tvec))
