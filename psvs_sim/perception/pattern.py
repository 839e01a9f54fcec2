"""Measurements on the accuracy pattern of Fig. 12 in one complex image (Section VI-D):
the depth of the pattern, a circle's diameter, and the distance between the centres of
the first and last circles of a row, all from the complex image alone.

Pipeline: the circles are bright, flat discs on a dark board, so the LED blob detector
finds them; they are paired between the views by the most probable candidate distance
(:func:`psvs_sim.perception.correspondence.pair_features`: the pattern is planar and
parallel to the image plane, so all its circles share one disparity), and reconstructed
with the paper's equations. A circle's diameter comes from its two horizontal edge
points, (u_c -+ r, v_c) in each view, reconstructed like any other pair; r is the
radius of the disc with the blob's light at its interior level (robust to blur).
No MuJoCo: it runs on an image of a real pattern seen by a real PSVS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.perception import stereo
from psvs_sim.perception.correspondence import MatchSettings, pair_features
from psvs_sim.perception.detection import Blob, DetectorSettings, brightness, detect_blobs
from psvs_sim.perception.two_view import PAPER_MODEL, model_name
from psvs_sim.targets import CirclePattern

#: circles are large flat discs: allow many, and big ones
PATTERN_DETECTOR = DetectorSettings(channel="mean", max_blobs=128, max_area_px=20000, min_contrast=0.1)


@dataclass
class PatternMeasurement:
    """What one complex image says about the pattern. Metres; NaN when not measurable."""

    n_blobs: int
    n_pairs: int
    centres_cam: np.ndarray  # (n_pairs, 3) reconstructed circle centres, camera frame
    diameters_m: np.ndarray  # (n_pairs,)
    depth_m: float  # mean Z of the circle centres
    diameter_m: float  # median circle diameter
    center_distance_m: float  # first to last circle of the middle row
    row_count: int  # circles found in that row
    disparity_mode_px: float | None
    centroid_sigma_px: float = float("nan")  # median centroid noise estimate of the paired circles
    mean_disparity_px: float = float("nan")  # mean u_left - u_right of the paired circles
    model: str = PAPER_MODEL  # the PSVS model of the reconstruction (perception.two_view)

    @property
    def complete(self) -> bool:
        return np.isfinite(self.center_distance_m)


def _radius_px(gray: np.ndarray, full: float, blob: Blob) -> float:
    """Radius of the uniform disc holding the blob's light at its interior level."""
    uc, vc = blob.centroid
    r0 = np.sqrt(blob.area_px / np.pi)
    h, w = gray.shape
    x0, x1 = int(max(np.floor(uc - r0 / 2), 0)), int(min(np.ceil(uc + r0 / 2) + 1, w))
    y0, y1 = int(max(np.floor(vc - r0 / 2), 0)), int(min(np.ceil(vc + r0 / 2) + 1, h))
    # In float32, as the detector's background: a window at the background is then level 0,
    # not a rounding residue that would make the radius absurd.
    level = float(np.median(gray[y0:y1, x0:x1].astype(np.float32))) / full - blob.background
    if level <= 0:
        return r0
    return float(np.sqrt(blob.flux / level / np.pi))


def measure_pattern(
    config,
    image: np.ndarray,
    pattern: CirclePattern = CirclePattern(),
    detector: DetectorSettings = PATTERN_DETECTOR,
    matcher: MatchSettings = MatchSettings(),
) -> PatternMeasurement:
    """Detect, pair and reconstruct the circles of ``pattern`` in one complex image."""
    stereo.check_config(config)
    gray, full = brightness(image, detector.channel)
    blobs = detect_blobs(image, detector).blobs
    c = np.array([b.centroid for b in blobs]).reshape(-1, 2)
    sig = np.array([b.sigma_px for b in blobs])
    pairs, mode = pair_features(config, c, sig, matcher) if len(blobs) >= 2 else ([], None)
    nan = float("nan")
    if not pairs:
        return PatternMeasurement(len(blobs), 0, np.zeros((0, 3)), np.zeros(0), nan, nan, nan, 0, mode, model=model_name(config))
    li = np.array([p[0] for p in pairs])
    ri = np.array([p[1] for p in pairs])
    radius = np.array([_radius_px(gray, full, b) for b in blobs])
    uvl, uvr = c[li], c[ri]
    dx_l, dx_r = np.c_[radius[li], np.zeros(len(li))], np.c_[radius[ri], np.zeros(len(ri))]
    pts = stereo.triangulate(config, np.vstack([uvl, uvl - dx_l, uvl + dx_l]), np.vstack([uvr, uvr - dx_r, uvr + dx_r]))
    n = len(pairs)
    centres, left_edge, right_edge = pts[:n], pts[n : 2 * n], pts[2 * n :]
    diam = np.linalg.norm(right_edge - left_edge, axis=1)
    # The middle row: circles whose image row is the median row, first and last along u.
    rows = _rows(uvl[:, 1], min_gap_px=0.5 * pattern.spacing_m * config.f_px / max(float(np.median(centres[:, 2])) + config.baseline_m / 2, 1e-6))
    mid = rows == np.sort(np.unique(rows))[len(np.unique(rows)) // 2]
    in_row = np.nonzero(mid)[0]
    row_count = len(in_row)
    dist = nan
    if row_count == pattern.cols:
        first, last = in_row[np.argmin(uvl[in_row, 0])], in_row[np.argmax(uvl[in_row, 0])]
        dist = float(np.linalg.norm(centres[last] - centres[first]))
    return PatternMeasurement(len(blobs), n, centres, diam, float(centres[:, 2].mean()), float(np.median(diam)), dist, row_count, mode,
                              float(np.median(np.r_[sig[li], sig[ri]])), float(np.mean(uvl[:, 0] - uvr[:, 0])), model_name(config))


def _rows(v: np.ndarray, min_gap_px: float) -> np.ndarray:
    """Row index of each image row coordinate: split where sorted v jumps by min_gap_px."""
    order = np.argsort(v)
    labels = np.empty(len(v), dtype=int)
    labels[order] = np.concatenate([[0], np.cumsum(np.diff(v[order]) > min_gap_px)])
    return labels
