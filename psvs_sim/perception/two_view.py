"""The calibrated general model of a built PSVS: two virtual cameras with their own
intrinsics and lens distortion (OpenCV's model) and any relative pose, as a calibration
measures them (:mod:`psvs_sim.calibration.built_psvs`).

Perception runs its correspondence, reconstruction and pose kernels unchanged on it,
through rectification: ``cv2.stereoRectify`` turns both views to a common orientation
(rows are epipolar lines, one focal length f and principal point, the right camera at
(B, 0, 0) of the rectified left one), which is exactly the paper's ideal PSVS of
construction case 2 with baseline B and no plate (eqs. 17-19): :attr:`equivalent`, whose
virtual left camera sits at (-B/2, 0, -B/2) of its own camera frame. A blob's centroid is
undistorted and rectified as a left-view pixel and as a right-view pixel (it may be
either), the candidate pairs take one from each, and the results come back to the PSVS's
camera frame by :attr:`T_cam_equivalent`.

The camera frame of a calibrated model is defined by its left virtual camera's pose
``T_cam_left`` (the drawing's: the real camera's frame cannot be seen in the images; the
hand-eye calibration then places it on the flange consistently).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from psvs_sim.errors import ConfigError
from psvs_sim.geometry import invert_pose, make_pose
from psvs_sim.optics.config import PSVSConfig

#: What every perception result records as its model.
PAPER_MODEL = "paper_eqs_12_19"
GENERAL_MODEL = "calibrated_general"
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)


@dataclass(frozen=True, eq=False)
class CalibratedPSVS:
    """Two calibrated virtual cameras. ``design``: the PSVS as drawn (image size, k,
    T_flange_cam); K_* 3x3 px, dist_* OpenCV coefficients (5, or 14 with the sensor
    tilt); T_cam_left / T_cam_right the virtual cameras' poses in the camera frame (m)."""

    design: PSVSConfig
    K_left: np.ndarray
    dist_left: np.ndarray
    K_right: np.ndarray
    dist_right: np.ndarray
    T_cam_left: np.ndarray
    T_cam_right: np.ndarray

    def __post_init__(self):
        for name in ("K_left", "K_right", "dist_left", "dist_right", "T_cam_left", "T_cam_right"):
            a = np.array(getattr(self, name), dtype=np.float64)
            want = {"K": (3, 3), "T": (4, 4)}.get(name[0])
            if (want is not None and a.shape != want) or (want is None and a.shape not in ((4,), (5,), (8,), (12,), (14,))):
                raise ConfigError(f"CalibratedPSVS.{name} has shape {a.shape}")
            if not np.isfinite(a).all():
                raise ConfigError(f"CalibratedPSVS.{name} has a non-finite entry")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.baseline_m <= 0.0:
            raise ConfigError(f"CalibratedPSVS: the right camera must lie to the +X side of the left one, got {self.T_left_right[:3, 3]}")

    @classmethod
    def from_config(cls, config: PSVSConfig) -> "CalibratedPSVS":
        """The model of a PSVS known exactly (a perfect calibration): its virtual pinholes
        (``PSVSConfig.virtual_camera_poses``, the right one at the plate's best single
        centre) with the real camera's K and lens; exact when the plate is thin."""
        poses = config.virtual_camera_poses()
        dist = config.opencv_distortion
        return cls(config.nominal(), config.K, dist, config.K, dist, poses["left"], poses["right"])

    # ---------------------------------------------------------------- the two views
    @cached_property
    def T_left_right(self) -> np.ndarray:
        return invert_pose(self.T_cam_left) @ self.T_cam_right

    @cached_property
    def _rectification(self):
        T_right_left = invert_pose(self.T_left_right)
        R1, R2, P1, P2, _, _, _ = cv2.stereoRectify(
            self.K_left, self.dist_left, self.K_right, self.dist_right, (self.width_px, self.height_px),
            T_right_left[:3, :3].copy(), T_right_left[:3, 3].reshape(3, 1).copy(), flags=cv2.CALIB_ZERO_DISPARITY, alpha=0)
        return R1, R2, P1, P2

    @cached_property
    def equivalent(self) -> PSVSConfig:
        """The ideal case-2 PSVS without a plate that the rectified views are."""
        _, _, P1, P2 = self._rectification
        d = self.design
        return PSVSConfig(baseline_m=self.baseline_m, k=d.k, focal_length_m=float(P1[0, 0]) * d.pixel_pitch_m,
                          width_px=d.width_px, height_px=d.height_px, pixel_pitch_m=d.pixel_pitch_m,
                          principal_point_px=(float(P1[0, 2]), float(P1[1, 2])), plate_thickness_m=0.0, case=2,
                          T_flange_cam=d.T_flange_cam, splitter_distance_m=d.splitter_distance_m,
                          mirror3_distance_m=d.mirror3_distance_m)

    @cached_property
    def T_cam_equivalent(self) -> np.ndarray:
        """The equivalent PSVS's camera frame in this model's camera frame."""
        R1 = self._rectification[0]
        b2 = self.baseline_m / 2
        return self.T_cam_left @ make_pose(R1.T) @ make_pose(t=[b2, 0.0, b2])

    def rectify(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) pixels of the complex image -> their rectified pixels as left-view and as
        right-view pixels ((N, 2) each, float64 C-contiguous)."""
        R1, R2, P1, P2 = self._rectification
        pts = np.ascontiguousarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        if pts.shape[0] == 0:
            return np.zeros((0, 2)), np.zeros((0, 2))
        left = cv2.undistortPoints(pts, self.K_left, self.dist_left, None, R1, P1, _CRITERIA).reshape(-1, 2)
        right = cv2.undistortPoints(pts, self.K_right, self.dist_right, None, R2, P2, _CRITERIA).reshape(-1, 2)
        return np.ascontiguousarray(left, dtype=np.float64), np.ascontiguousarray(right, dtype=np.float64)

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) points of the equivalent PSVS -> this model's camera frame."""
        T = self.T_cam_equivalent
        return np.asarray(points, float) @ T[:3, :3].T + T[:3, 3]

    def project(self, points_cam) -> np.ndarray:
        """(2, N, 2) pixels of camera-frame points in the left and right views (OpenCV)."""
        p = np.asarray(points_cam, float).reshape(-1, 3)
        out = []
        for K, dist, T in ((self.K_left, self.dist_left, self.T_cam_left), (self.K_right, self.dist_right, self.T_cam_right)):
            R = T[:3, :3].T
            uv, _ = cv2.projectPoints(p, cv2.Rodrigues(R)[0], -R @ T[:3, 3], K, dist)
            out.append(uv.reshape(-1, 2))
        return np.array(out)

    # ---------------------------------------------------------------- what perception reads
    @property
    def width_px(self) -> int:
        return self.design.width_px

    @property
    def height_px(self) -> int:
        return self.design.height_px

    @property
    def k(self) -> float:
        return self.design.k

    @property
    def T_flange_cam(self) -> np.ndarray:
        return self.design.T_flange_cam

    @cached_property
    def baseline_m(self) -> float:
        """B: the distance between the two virtual optical centres."""
        return float(np.linalg.norm(self.T_left_right[:3, 3])) if self.T_left_right[0, 3] > 0 else -1.0

    @property
    def f_px(self) -> float:
        return self.equivalent.f_px

    @property
    def K(self) -> np.ndarray:
        return self.equivalent.K

    @property
    def principal_point(self) -> tuple[float, float]:
        return self.equivalent.principal_point

    # ---------------------------------------------------------------- files
    def to_dict(self) -> dict:
        return {"design": self.design.to_dict(), "K_left_px": self.K_left.tolist(), "dist_left": self.dist_left.tolist(),
                "K_right_px": self.K_right.tolist(), "dist_right": self.dist_right.tolist(),
                "T_cam_left": self.T_cam_left.tolist(), "T_cam_right": self.T_cam_right.tolist()}

    @classmethod
    def from_dict(cls, d: dict, where: str = "calibration") -> "CalibratedPSVS":
        if not isinstance(d, dict):
            raise ConfigError(f"{where}: the general model must be a mapping")
        keys = ("design", "K_left_px", "dist_left", "K_right_px", "dist_right", "T_cam_left", "T_cam_right")
        missing = [k for k in keys if k not in d]
        if missing:
            raise ConfigError(f"{where}: the general model lacks {missing}")
        return cls(PSVSConfig.from_dict(d["design"]), d["K_left_px"], d["dist_left"], d["K_right_px"], d["dist_right"],
                   d["T_cam_left"], d["T_cam_right"])


def model_name(config) -> str:
    """Which model perception uses with ``config``: the paper's equations or the general one."""
    return GENERAL_MODEL if isinstance(config, CalibratedPSVS) else PAPER_MODEL


def transform_covariance6(T: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """A 6x6 pose covariance (translation, rotation vector, both in the old camera frame)
    in a frame rotated by T's rotation: B C B^T with B = diag(R, R)."""
    B = np.zeros((6, 6))
    B[:3, :3] = B[3:, 3:] = T[:3, :3]
    return B @ cov @ B.T
