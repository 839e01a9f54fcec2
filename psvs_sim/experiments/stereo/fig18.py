"""The paper's Fig. 18: PSVS versus a two-camera rig of the same baseline (Section VII).

Both sensors look at the Fig. 12 pattern (white 10 mm circles, 20 mm apart, 3 x 5, on a
black board) placed every 100 mm from 500 to 1900 mm along their optical axis, facing them.
From each sensor's images the circles are found (:func:`circle_blobs`), paired by
grid position, reconstructed with the sensor's *calibrated* model, and three quantities
are measured, as in the paper:

* ``diameter``: a circle's diameter along X (10 mm) -- the 3-D distance of the circle's
  left and right edge points (centroid -+ half the blob's X extent, see
  :func:`circle_blobs`), averaged over the 15 circles;
* ``centre_distance``: the distance of the centres of the first and last circles of a
  column, along Y (40 mm), averaged over the 5 columns;
* ``depth``: z of the pattern's centre (mean of the 15 reconstructed centres) in the
  sensor's measuring frame (PSVS: the real camera's centre O; rig: the left camera).

The PSVS is measured in its rendered *complex* image: the pattern (90 mm of circles) is
narrower than the baseline, so its two views do not overlap; blobs right of the principal
point belong to the left (reflected) view. The rig's two images come from its two cameras.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np
from matplotlib.figure import Figure

from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.stereo.camera import StereoRigCamera, add_stereo_rig
from psvs_sim.experiments.stereo.reconstruct import Rectification, reconstruct
from psvs_sim.geometry import invert_pose, make_pose, transform_points
from psvs_sim.perception.stereo import triangulate
from psvs_sim.progress import note
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sensor.mujoco_camera import make_lean, set_mocap_pose
from psvs_sim.sensor.psvs_rig import add_psvs
from psvs_sim.sensor.target_models import add_circle_pattern
from psvs_sim.targets import CirclePattern

DISTANCES_M = np.round(np.arange(0.5, 1.90001, 0.1), 3)
PATTERN = CirclePattern()
QUANTITIES = ("diameter", "centre_distance", "depth")


@dataclass
class Measurement:
    distance_m: float
    diameter_m: float
    centre_distance_m: float
    depth_m: float
    depth_true_m: float
    note: str = ""  # why nothing was measured (NaN values), e.g. the pattern left an image


def _not_measured(distance_m: float, depth_true_m: float, why: str) -> Measurement:
    return Measurement(distance_m, np.nan, np.nan, np.nan, depth_true_m, why)


def circle_blobs(image: np.ndarray, min_area_px: int = 4) -> np.ndarray:
    """Bright circles of the pattern: (N, 3) rows (u, v, width along X in px).

    Perception's LED detector groups nearby spots (it is built for three sparse LEDs), so
    the pattern's 15 tightly spaced circles get this plain one: threshold halfway between
    the background and the brightest level, connected components, then (local) background-
    subtracted intensity moments over each component grown by 2 px (its grey edge pixels).

    Width along X: a blur of variance s^2 adds s^2 to both second moments, so 4 sqrt(mu20)
    overestimates a small circle (+3 % at 8 px with the default 0.5 px blur). The flux
    (m00) is blur-invariant: area = m00 / plateau level, and for an ellipse of semi-axes
    a (X) and b (Y), a = sqrt(area / pi * a / b) with a / b = sqrt(mu20 / mu02) to first
    order in s^2. The plateau is the median over the component's interior (eroded by 1 px)."""
    gray = (image if image.ndim == 2 else image.mean(axis=2)).astype(np.float64)
    background = float(np.median(gray))
    top = float(np.percentile(gray, 99.9))
    if top - background < 20.0:
        return np.zeros((0, 3))
    mask = (gray > 0.5 * (background + top)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = []
    kernel = np.ones((5, 5), np.uint8)
    for i in range(1, n):
        x, y, w, h, area = stats[i]
        if area < min_area_px:
            continue
        x0, y0, x1, y1 = max(x - 3, 0), max(y - 3, 0), min(x + w + 3, gray.shape[1]), min(y + h + 3, gray.shape[0])
        own = cv2.dilate((labels[y0:y1, x0:x1] == i).astype(np.uint8), kernel) > 0
        patch = gray[y0:y1, x0:x1]
        # The board around a circle is not the image's background: its level, taken from
        # the patch outside the grown component, would otherwise inflate mu20 by far pixels.
        ring = patch[~own & (labels[y0:y1, x0:x1] == 0)]
        local = float(np.median(ring)) if ring.size else background
        # Signed weights: clipping the noise at zero would rectify it into a bias in the wings.
        wgt = np.where(own, patch - local, 0.0)
        vs, us = np.mgrid[y0:y1, x0:x1]
        m00 = wgt.sum()
        uc, vc = (wgt * us).sum() / m00, (wgt * vs).sum() / m00
        mu20 = (wgt * (us - uc) ** 2).sum() / m00
        mu02 = (wgt * (vs - vc) ** 2).sum() / m00
        core = cv2.erode((labels[y0:y1, x0:x1] == i).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        plateau = float(np.median(patch[core])) - local if core.any() else float(patch.max()) - local
        area_px = m00 / plateau
        out.append((uc, vc, 2.0 * np.sqrt(area_px / np.pi * np.sqrt(mu20 / mu02))))
    return np.array(out).reshape(-1, 3)


def blob_grid(image: np.ndarray, pattern: CirclePattern, u_split: float | None = None):
    """The pattern's circles sorted into (rows, cols, 3) grids of (u, v, width_x_px): one grid,
    or the (left, right) grids of a complex image split at ``u_split``."""
    n = pattern.rows * pattern.cols
    feats = circle_blobs(image)
    groups = [feats] if u_split is None else [feats[feats[:, 0] > u_split], feats[feats[:, 0] <= u_split]]
    out = []
    for g in groups:
        if len(g) != n:
            raise InvalidInputError(f"found {len(g)} circles of the pattern in a view, expected {n} (pattern not fully visible?)")
        g = g[np.argsort(g[:, 1])].reshape(pattern.rows, pattern.cols, 3)
        out.append(np.take_along_axis(g, np.argsort(g[:, :, 0], axis=1)[:, :, None], axis=1))
    return out[0] if u_split is None else tuple(out)


def measure(grid_left, grid_right, reconstruct_fn, depth_true_m: float, distance_m: float) -> Measurement:
    """The three quantities from paired grids; ``reconstruct_fn(uv_left, uv_right) -> (N, 3)``."""
    L, R = grid_left.reshape(-1, 3), grid_right.reshape(-1, 3)
    centres = reconstruct_fn(L[:, :2], R[:, :2])
    dL, dR = L[:, 2:3] / 2 * [1.0, 0.0], R[:, 2:3] / 2 * [1.0, 0.0]
    edges_m = reconstruct_fn(L[:, :2] - dL, R[:, :2] - dR)
    edges_p = reconstruct_fn(L[:, :2] + dL, R[:, :2] + dR)
    diameter = np.linalg.norm(edges_p - edges_m, axis=1).mean()
    c = centres.reshape(grid_left.shape[0], grid_left.shape[1], 3)
    centre_distance = np.linalg.norm(c[-1] - c[0], axis=1).mean()
    return Measurement(distance_m, float(diameter), float(centre_distance), float(centres[:, 2].mean()), depth_true_m)


class _PatternScene:
    """A lean bench: the sensor on a mocap mount at the world origin, the pattern on a mocap body."""

    def __init__(self, add_sensor, width: int, height: int):
        spec = mujoco.MjSpec()
        make_lean(spec, width, height)
        spec.visual.quality.offsamples = 8  # as in calibration: grey-level edges
        spec.visual.map.zfar = 200.0
        mount = spec.worldbody.add_body()
        mount.name = "mount"
        mount.mocap = True
        add_sensor(mount)
        add_circle_pattern(spec, PATTERN, "pattern")
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        set_mocap_pose(self.model, self.data, "mount", np.eye(4))

    def place_pattern(self, T_world_pattern) -> None:
        set_mocap_pose(self.model, self.data, "pattern", T_world_pattern)
        mujoco.mj_forward(self.model, self.data)


def sweep_psvs(truth, calibrated, distances_m=DISTANCES_M, effects=None, seed: int = 0, progress: bool = False) -> list[Measurement]:
    """The PSVS ``truth`` renders complex images (with sensor ``effects``; None = the
    default ``SensorEffects``); ``calibrated`` reconstructs (a ``PSVSConfig``: the paper's
    equations; a ``CalibratedPSVS``: the general model)."""
    scene = _PatternScene(lambda body: add_psvs(body, truth), truth.width_px, truth.height_px)
    cam = ComplexCamera(scene.model, truth, effects=effects or SensorEffects(), rng=seed)
    T_world_cam = truth.T_flange_cam
    out = []
    try:
        for D in distances_m:
            scene.place_pattern(T_world_cam @ make_pose(t=[0.0, 0.0, D]))
            frame = cam.render(scene.data)
            try:
                gl, gr = blob_grid(frame.image, PATTERN, u_split=calibrated.principal_point[0])
                out.append(measure(gl, gr, lambda a, b: triangulate(calibrated, a, b), float(D), float(D)))
            except InvalidInputError as exc:
                out.append(_not_measured(float(D), float(D), str(exc)))
            _progress(progress, "PSVS", out[-1])
    finally:
        cam.close()
    return out


def sweep_rig(truth, calibrated, distances_m=DISTANCES_M, effects=None, seed: int = 0, progress: bool = False,
              label: str = "rig") -> list[Measurement]:
    """The rig ``truth`` renders two monochrome images with the same sensor ``effects`` as the
    PSVS; ``calibrated`` (a StereoRigConfig) reconstructs (OpenCV rectification + eq. 1).
    The pattern is centred between the cameras."""
    scene = _PatternScene(lambda body: add_stereo_rig(body, truth), truth.width, truth.height)
    rect = Rectification.of(calibrated)
    out = []
    with StereoRigCamera(scene.model, truth, effects=effects or SensorEffects(), rng=seed) as cam:
        for D in distances_m:
            T_world_pattern = truth.T_flange_rig @ make_pose(t=[0.0, 0.0, D])
            scene.place_pattern(T_world_pattern)
            cap = cam.capture(scene.data)
            centre_left = transform_points(invert_pose(truth.T_flange_left) @ T_world_pattern, np.zeros((1, 3)))[0]
            try:
                gl, gr = blob_grid(cap.left, PATTERN), blob_grid(cap.right, PATTERN)
                out.append(measure(gl, gr, lambda a, b: reconstruct(calibrated, a, b, rect), float(centre_left[2]), float(D)))
            except InvalidInputError as exc:
                out.append(_not_measured(float(D), float(centre_left[2]), str(exc)))
            _progress(progress, label, out[-1])
    return out


def _progress(on: bool, label: str, m: Measurement) -> None:
    if m.note:
        note(f"fig18 {label}", f"{m.distance_m * 1e3:.0f} mm: not measured: {m.note}", enabled=on)
    else:
        note(f"fig18 {label}", f"{m.distance_m * 1e3:.0f} mm: diameter {m.diameter_m * 1e3:.3f} mm, "
                              f"centre distance {m.centre_distance_m * 1e3:.3f} mm, "
                              f"depth error {(m.depth_m - m.depth_true_m) * 1e3:+.2f} mm", enabled=on)


def error_rows(system: str, ms: list[Measurement], pattern: CirclePattern = PATTERN) -> list[dict]:
    """Per distance: measured values and errors (mm and %); None where nothing was measured."""
    true_d, true_c = pattern.diameter_m, (pattern.rows - 1) * pattern.spacing_m
    rows = []
    for m in ms:
        rows.append({k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in {
            "system": system, "distance_mm": m.distance_m * 1e3,
            "diameter_mm": m.diameter_m * 1e3, "diameter_error_mm": (m.diameter_m - true_d) * 1e3,
            "diameter_error_pct": 100 * (m.diameter_m / true_d - 1),
            "centre_distance_mm": m.centre_distance_m * 1e3, "centre_distance_error_mm": (m.centre_distance_m - true_c) * 1e3,
            "centre_distance_error_pct": 100 * (m.centre_distance_m / true_c - 1),
            "depth_true_mm": m.depth_true_m * 1e3, "depth_mm": m.depth_m * 1e3, "depth_error_mm": (m.depth_m - m.depth_true_m) * 1e3,
            "depth_error_pct": 100 * (m.depth_m / m.depth_true_m - 1), "note": m.note,
        }.items()})
    return rows


def summary(rows: list[dict]) -> dict:
    """Mean absolute error (mm and %) of each quantity per system, over the distances it measured."""
    out = {}
    for system in dict.fromkeys(r["system"] for r in rows):
        sel = [r for r in rows if r["system"] == system and r["depth_mm"] is not None]
        out[system] = {f"{q}_mean_abs_error_{u}": float(np.mean([abs(r[f"{q}_error_{u}"]) for r in sel]))
                       for q in QUANTITIES for u in ("mm", "pct")}
        out[system]["depth_max_abs_error_pct"] = float(max(abs(r["depth_error_pct"]) for r in sel))
        out[system]["distances_measured_mm"] = [r["distance_mm"] for r in sel]
    return out


def plot_fig18(rows: list[dict], title: str):
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    axes = fig.subplots(1, 3)
    labels = {"diameter": "10 mm circle diameter along X", "centre_distance": "40 mm centre distance along Y", "depth": "depth z"}
    for ax, q in zip(axes, QUANTITIES):
        for system in dict.fromkeys(r["system"] for r in rows):
            sel = [r for r in rows if r["system"] == system]
            ax.plot([r["distance_mm"] for r in sel], [np.nan if r[f"{q}_error_pct"] is None else r[f"{q}_error_pct"] for r in sel],
                    "o-", ms=3, label=system)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("real distance from the target (mm)")
        ax.set_ylabel("error (%)")
        ax.set_title(labels[q], fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=11)
    return fig
