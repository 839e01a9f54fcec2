"""Configuration and pure geometry of a two-camera stereo rig (seed 002; the paper's Section VII).

Frames: the *rig* frame is the nominal frame of the rig (OpenCV axes: +Z forward, +X from
the left camera toward the right one, +Y down), origin midway between the nominal optical
centres. Each camera has its own intrinsics ``K_left``/``K_right`` and its own mounting
``T_rig_left``/``T_rig_right``; ``T_flange_rig`` mounts the rig on the arm's flange
(body ``psvs_mount``). Measurements are expressed in the *left camera* frame, as OpenCV's
``stereoCalibrate`` does, so a calibrated rig (which knows nothing of the nominal rig frame)
and the true one report the same quantities.

Realistic imperfections (:meth:`StereoRigConfig.realistic`), the ones the paper blames for
a rig's errors ("camera parallelism was a difficult procedure"), defaults chosen as typical
of two off-the-shelf cameras of the same model screwed to one bar:

* focal lengths differ by 0.8 % between the cameras (lens-to-lens tolerance of a few
  tenths of a percent to about 1 %), with fx != fy by 0.1 %;
* principal points a few pixels off the image centre (+2.5/-1.5 px and -3.0/+2.0 px);
* the right camera's optical axis toed in by 0.25 deg, tilted by 0.15 deg and rolled by
  0.10 deg relative to the left one;
* the right camera displaced by (0.3, -0.4, 0.5) mm from its nominal place.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace as _dc_replace

import numpy as np

from psvs_sim.errors import ConfigError, FileFormatError, InvalidInputError
from psvs_sim.fileio import require
from psvs_sim.geometry import invert_pose, make_pose, rpy_to_matrix, transform_points
from psvs_sim.validation import finite_array, int_in_range, pose_matrix, positive

#: Default camera: a 640 x 480 sensor with the focal length in pixels of the PSVS camera
#: (16.276 mm active focal length, Section VI-D, on 9.9 um pixels).
DEFAULT_WIDTH = 640
DEFAULT_HEIGHT = 480
DEFAULT_FOCAL_PX = 1644.0
#: The rig hangs 80 mm in front of the flange, looking along the flange's z axis.
DEFAULT_T_FLANGE_RIG = make_pose(np.eye(3), [0.0, 0.0, 0.08])


def intrinsics(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """The OpenCV camera matrix K."""
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class StereoRigConfig:
    """Two pinhole cameras (no lens distortion: the simulated cameras are exact pinholes)."""

    K_left: np.ndarray
    K_right: np.ndarray
    T_rig_left: np.ndarray
    T_rig_right: np.ndarray
    width: int = DEFAULT_WIDTH
    height: int = DEFAULT_HEIGHT
    T_flange_rig: np.ndarray = field(default_factory=lambda: DEFAULT_T_FLANGE_RIG.copy())

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        set_("width", int_in_range(self.width, "StereoRigConfig.width", 16, 8192))
        set_("height", int_in_range(self.height, "StereoRigConfig.height", 16, 8192))
        for name in ("K_left", "K_right"):
            K = finite_array(getattr(self, name), f"StereoRigConfig.{name}", (3, 3))
            if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] or K[0, 1]:
                raise ConfigError(f"StereoRigConfig.{name} must be [[fx,0,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0, got {K.tolist()}")
            set_(name, K.copy())
        for name in ("T_rig_left", "T_rig_right", "T_flange_rig"):
            set_(name, pose_matrix(getattr(self, name), f"StereoRigConfig.{name}").copy())
        if self.baseline_m < 1e-3:
            raise ConfigError(f"StereoRigConfig: the optical centres are {self.baseline_m * 1e3:.3f} mm apart; a stereo rig needs a baseline")
        p_right_in_left = self.T_left_right[:3, 3]
        if p_right_in_left[0] <= 0:
            raise ConfigError("StereoRigConfig: the right camera must lie at +X of the left camera (disparity u_left - u_right > 0)")

    @classmethod
    def ideal(cls, baseline_m: float = 0.100, focal_px: float = DEFAULT_FOCAL_PX, width: int = DEFAULT_WIDTH,
              height: int = DEFAULT_HEIGHT, K: np.ndarray | None = None, T_flange_rig=None) -> "StereoRigConfig":
        """Two identical, exactly parallel cameras ``baseline_m`` apart along X (eq. 1 holds exactly).
        ``K`` (both cameras) overrides ``focal_px`` and the centred principal point."""
        b = positive(baseline_m, "baseline_m")
        if K is None:
            f = positive(focal_px, "focal_px")
            K = intrinsics(f, f, (width - 1) / 2.0, (height - 1) / 2.0)
        return cls(K, K, make_pose(t=[-b / 2, 0, 0]), make_pose(t=[b / 2, 0, 0]), width, height,
                   DEFAULT_T_FLANGE_RIG if T_flange_rig is None else T_flange_rig)

    @classmethod
    def realistic(cls, baseline_m: float = 0.100, focal_px: float = DEFAULT_FOCAL_PX, width: int = DEFAULT_WIDTH,
                  height: int = DEFAULT_HEIGHT, K: np.ndarray | None = None, T_flange_rig=None, *,
                  focal_mismatch: float = 0.008, aspect: float = 0.001,
                  pp_offset_left_px=(2.5, -1.5), pp_offset_right_px=(-3.0, 2.0),
                  toe_in_deg: float = 0.25, tilt_deg: float = 0.15, roll_deg: float = 0.10,
                  right_offset_mm=(0.3, -0.4, 0.5)) -> "StereoRigConfig":
        """The ideal rig with the mounting and lens imperfections of the module docstring.

        ``toe_in_deg`` turns the right camera's axis toward the left one (about its Y),
        ``tilt_deg`` about X, ``roll_deg`` about Z."""
        base = cls.ideal(baseline_m, focal_px, width, height, K, T_flange_rig)
        K0 = base.K_left
        pl = finite_vector2(pp_offset_left_px, "pp_offset_left_px")
        pr = finite_vector2(pp_offset_right_px, "pp_offset_right_px")
        K_left = intrinsics(K0[0, 0], K0[1, 1] * (1 + aspect), K0[0, 2] + pl[0], K0[1, 2] + pl[1])
        s = 1 + focal_mismatch
        K_right = intrinsics(K0[0, 0] * s, K0[1, 1] * s * (1 + aspect), K0[0, 2] + pr[0], K0[1, 2] + pr[1])
        # Toe-in: the right camera (at +X) looks slightly toward -X, a negative rotation about +Y.
        R = rpy_to_matrix(np.radians(tilt_deg), -np.radians(toe_in_deg), np.radians(roll_deg))
        dt = finite_array(right_offset_mm, "right_offset_mm", (3,)) * 1e-3
        T_rig_right = make_pose(R, base.T_rig_right[:3, 3] + dt)
        return cls(K_left, K_right, base.T_rig_left, T_rig_right, width, height, base.T_flange_rig)

    # --- derived geometry -------------------------------------------------------------
    @property
    def T_left_right(self) -> np.ndarray:
        """Pose of the right camera in the left camera frame."""
        return invert_pose(self.T_rig_left) @ self.T_rig_right

    @property
    def baseline_m(self) -> float:
        """Distance between the optical centres."""
        return float(np.linalg.norm(self.T_rig_right[:3, 3] - self.T_rig_left[:3, 3]))

    @property
    def T_flange_left(self) -> np.ndarray:
        """Hand-eye transform of the left camera (what ``calibrateHandEye`` estimates)."""
        return self.T_flange_rig @ self.T_rig_left

    @property
    def image_size(self) -> tuple[int, int]:
        return (self.width, self.height)

    def replace(self, **changes) -> "StereoRigConfig":
        return _dc_replace(self, **changes)

    def project(self, points_left) -> tuple[np.ndarray, np.ndarray]:
        """Exact pinhole projections (u, v) in both images of points given in the left camera frame."""
        P = finite_array(points_left, "points_left", (None, 3))
        P_right = transform_points(invert_pose(self.T_left_right), P)
        return _pinhole(self.K_left, P, "left"), _pinhole(self.K_right, P_right, "right")

    def to_dict(self) -> dict:
        """JSON-ready description, lengths in mm (the edge of the code)."""
        mm = lambda T: np.concatenate([T[:3, :3].ravel(), T[:3, 3] * 1e3]).tolist()  # noqa: E731
        return {
            "width_px": self.width, "height_px": self.height,
            "K_left_px": self.K_left.tolist(), "K_right_px": self.K_right.tolist(),
            "T_rig_left_R_t_mm": mm(self.T_rig_left), "T_rig_right_R_t_mm": mm(self.T_rig_right),
            "T_flange_rig_R_t_mm": mm(self.T_flange_rig),
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "StereoRigConfig") -> "StereoRigConfig":
        def pose(key):
            v = finite_array(require(d, key, where), f"{where}.{key}", (12,))
            return make_pose(v[:9].reshape(3, 3), v[9:] * 1e-3)

        try:
            return cls(np.array(require(d, "K_left_px", where), float), np.array(require(d, "K_right_px", where), float),
                       pose("T_rig_left_R_t_mm"), pose("T_rig_right_R_t_mm"),
                       require(d, "width_px", where), require(d, "height_px", where), pose("T_flange_rig_R_t_mm"))
        except (InvalidInputError, TypeError, ValueError, OverflowError) as exc:  # OverflowError: a JSON integer beyond any float
            raise FileFormatError(f"{where}: {exc}") from None


def finite_vector2(v, name: str) -> np.ndarray:
    return finite_array(v, name, (2,))


def _pinhole(K: np.ndarray, P: np.ndarray, which: str) -> np.ndarray:
    if np.any(P[:, 2] <= 0):
        raise InvalidInputError(f"a point lies behind the {which} camera (z <= 0 in its frame)")
    uv = (K @ (P / P[:, 2:3]).T).T
    return uv[:, :2]


# --- seed 002's parallel-stereo equations ------------------------------------------------
def parallel_reconstruct(uv_left, uv_right, focal_px: float, baseline_m: float, cx: float, cy: float) -> np.ndarray:
    """Seed 002 eq. (1): X = xL b / d, Y = yL b / d, Z = f b / d with d = xL - xR, for two
    identical parallel (or rectified) cameras; xL, yL measured from the principal point.
    Returns points in the left camera frame (metres)."""
    uvL = finite_array(uv_left, "uv_left", (None, 2))
    uvR = finite_array(uv_right, "uv_right", (uvL.shape[0], 2))
    d = uvL[:, 0] - uvR[:, 0]
    if np.any(d <= 0):
        raise InvalidInputError("disparity u_left - u_right must be > 0 for every point (a point at or beyond infinity)")
    b = baseline_m
    return np.column_stack([(uvL[:, 0] - cx) * b / d, (uvL[:, 1] - cy) * b / d, focal_px * b / d])


def depth_error(depth_m, focal_px: float, baseline_m: float, disparity_error_px: float = 1.0) -> np.ndarray:
    """Seed 002 eq. (2): dZ = Z^2 dd / (f b), the depth error caused by a disparity error dd."""
    Z = np.asarray(depth_m, dtype=float)
    return Z**2 * disparity_error_px / (focal_px * baseline_m)
