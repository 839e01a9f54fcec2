"""3-D reconstruction with a (calibrated) two-camera rig: OpenCV rectification, then seed 002's eq. (1).

Rectification (``cv2.stereoRectify``) rotates both image planes so that the cameras are
parallel and share one focal length f and one principal point; in the rectified images
eq. (1) of seed 002 holds exactly. Points come back in the (unrectified) left camera frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from psvs_sim.experiments.stereo.rig import StereoRigConfig, parallel_reconstruct
from psvs_sim.validation import finite_array


@dataclass(frozen=True, eq=False)
class Rectification:
    R1: np.ndarray  # left camera frame -> rectified left frame
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray

    @property
    def focal_px(self) -> float:
        return float(self.P1[0, 0])

    @property
    def baseline_m(self) -> float:
        # P2 = [[f, 0, cx, -f b], ...] for a horizontal rectified pair.
        return float(-self.P2[0, 3] / self.P2[0, 0])

    @classmethod
    def of(cls, config: StereoRigConfig) -> "Rectification":
        T_right_left = np.linalg.inv(config.T_left_right)  # OpenCV's (R, T): x_right = R x_left + T
        R1, R2, P1, P2, *_ = cv2.stereoRectify(
            config.K_left, np.zeros(5), config.K_right, np.zeros(5), config.image_size,
            T_right_left[:3, :3], T_right_left[:3, 3:4], flags=cv2.CALIB_ZERO_DISPARITY, alpha=-1)
        return cls(R1, R2, P1, P2)

    def rectify_points(self, config: StereoRigConfig, uv_left, uv_right) -> tuple[np.ndarray, np.ndarray]:
        uvL = finite_array(uv_left, "uv_left", (None, 2)).reshape(-1, 1, 2)
        uvR = finite_array(uv_right, "uv_right", (uvL.shape[0], 2)).reshape(-1, 1, 2)
        rl = cv2.undistortPoints(uvL, config.K_left, None, R=self.R1, P=self.P1).reshape(-1, 2)
        rr = cv2.undistortPoints(uvR, config.K_right, None, R=self.R2, P=self.P2).reshape(-1, 2)
        return rl, rr


def reconstruct(config: StereoRigConfig, uv_left, uv_right, rectification: Rectification | None = None) -> np.ndarray:
    """3-D points (metres, left camera frame) from matched pixels of the two images."""
    rect = rectification or Rectification.of(config)
    rl, rr = rect.rectify_points(config, uv_left, uv_right)
    # Eq. (1) in the rectified left frame; yL and yR agree up to noise, so average them.
    ry = np.column_stack([rl[:, 0], 0.5 * (rl[:, 1] + rr[:, 1])])
    P_rect = parallel_reconstruct(ry, rr, rect.focal_px, rect.baseline_m, rect.P1[0, 2], rect.P1[1, 2])
    return P_rect @ rect.R1  # R1^T maps the rectified frame back to the left camera frame
