"""Seed 002's focal-length fit: f in pixels from measured (distance, disparity) pairs.

Seed 002 measured a target point at distances Z from 100 to 2000 mm with a calibrated,
rectified pair (b = 128 mm known from calibration) and fitted f of Z = f b / d (eq. 1) by
least squares: f = sum(Z_i b/d_i) / sum((b/d_i)^2), the minimiser of sum (Z_i - f b/d_i)^2.
Here the "measurement" renders a small disc facing the rig midway between the cameras
(:class:`psvs_sim.experiments.stereo.point_bench.PointBench`), finds its centroid in each image, and
takes d = u_left - u_right.
Distances at which the disc leaves either image are skipped and reported (the 877 px lens
cannot see a point 64 mm off its axis at 100 mm in a 640 px wide image).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.stereo.point_bench import PointBench
from psvs_sim.experiments.stereo.rig import StereoRigConfig, depth_error
from psvs_sim.progress import Progress
from psvs_sim.validation import finite_vector

#: Seed 002's system: b = 128 mm, lenses of 6 mm and 2.5 mm = 877.68 px and 408.26 px, 640 x 480.
SEED002_BASELINE_M = 0.128
SEED002_LENSES_PX = {"6mm": 877.68, "2.5mm": 408.26}
DISTANCES_M = np.arange(0.1, 2.0001, 0.1)


def fit_focal_px(depth_m, disparity_px, baseline_m: float) -> float:
    """Least-squares f of Z = f b / d (seed 002, eq. 1) with b known."""
    Z = finite_vector(depth_m, "depth_m")
    d = finite_vector(disparity_px, "disparity_px", Z.size)
    if Z.size < 2:
        raise InvalidInputError(f"the focal-length fit needs at least 2 (Z, d) pairs, got {Z.size}")
    if np.any(d <= 0):
        raise InvalidInputError("every disparity must be > 0 px")
    x = baseline_m / d
    return float(np.dot(Z, x) / np.dot(x, x))


@dataclass
class FocalFit:
    name: str
    focal_true_px: float
    focal_fit_px: float
    baseline_m: float
    depth_m: np.ndarray
    disparity_px: np.ndarray
    skipped_m: list

    @property
    def error_pct(self) -> float:
        return 100.0 * (self.focal_fit_px / self.focal_true_px - 1.0)

    def to_dict(self) -> dict:
        return {
            "lens": self.name, "focal_true_px": self.focal_true_px, "focal_fit_px": self.focal_fit_px,
            "focal_error_pct": self.error_pct, "baseline_mm": self.baseline_m * 1e3,
            "depth_mm": (self.depth_m * 1e3).tolist(), "disparity_px": self.disparity_px.tolist(),
            "skipped_depth_mm": [z * 1e3 for z in self.skipped_m],
            "depth_error_for_1px_mm": (depth_error(self.depth_m, self.focal_fit_px, self.baseline_m) * 1e3).tolist(),
        }


def measure_disparities(rig: StereoRigConfig, distances_m=DISTANCES_M, progress: bool = False) -> tuple[np.ndarray, np.ndarray, list]:
    """Render the disc at each distance (left-camera z) midway between the cameras and measure
    its disparity. Returns (depths used, disparities, skipped depths)."""
    distances_m = np.asarray(distances_m, float)
    used, disparities, skipped = [], [], []
    with PointBench(rig, float(distances_m.max())) as bench, \
            Progress("focal fit", len(distances_m), unit="depths", enabled=progress) as bar:
        half_b = 0.5 * rig.T_left_right[:3, 3]
        for Z in distances_m:
            p_left = np.array([half_b[0], half_b[1], Z])
            if not bench.visible(p_left):
                skipped.append(float(Z))
                bar.update(text=f"Z = {Z * 1e3:.0f} mm: outside the views")
                continue
            bench.place_disc_in_left(p_left)
            try:
                uvL, uvR, _ = bench.measure()
            except InvalidInputError as exc:
                raise InvalidInputError(f"focal-length fit at Z = {Z * 1e3:.0f} mm: {exc}") from None
            used.append(float(Z))
            disparities.append(float(uvL[0] - uvR[0]))
            bar.update(text=f"Z = {Z * 1e3:.0f} mm, d = {disparities[-1]:.2f} px")
    return np.array(used), np.array(disparities), skipped


def seed002_fits(distances_m=DISTANCES_M, progress: bool = False) -> list[FocalFit]:
    """Both of seed 002's lenses: an ideal rig with b = 128 mm, 640 x 480, f as configured."""
    out = []
    for name, f in SEED002_LENSES_PX.items():
        rig = StereoRigConfig.ideal(baseline_m=SEED002_BASELINE_M, focal_px=f, width=640, height=480)
        Z, d, skipped = measure_disparities(rig, distances_m, progress)
        out.append(FocalFit(name, f, fit_focal_px(Z, d, SEED002_BASELINE_M), SEED002_BASELINE_M, Z, d, skipped))
    return out


def plot_fig6_fig7(fits: list[FocalFit]):
    """Seed 002's Fig. 6 (distance vs disparity: measured points, fitted Z = f b / d) and
    Fig. 7 (depth error for a 1 px disparity error vs range, eq. 2). Returns two Figures."""
    fig6, fig7 = Figure(figsize=(6, 4.2), layout="constrained"), Figure(figsize=(6, 4.2), layout="constrained")
    ax6, ax7 = fig6.add_subplot(), fig7.add_subplot()
    for fit, style in zip(fits, (":", "-")):
        dd = np.linspace(fit.disparity_px.min() * 0.9, fit.disparity_px.max() * 1.05, 200)
        ax6.plot(fit.disparity_px, fit.depth_m * 1e3, "o", ms=4, label=f"{fit.name} measured")
        ax6.plot(dd, fit.focal_fit_px * fit.baseline_m / dd * 1e3, style, label=f"{fit.name}: Z = f b / d, f = {fit.focal_fit_px:.2f} px")
        zz = np.linspace(0.1, 2.0, 200)
        ax7.plot(zz * 1e3, depth_error(zz, fit.focal_fit_px, fit.baseline_m) * 1e3, style, label=f"{fit.name} (f = {fit.focal_fit_px:.1f} px)")
    ax6.set_xlabel("disparity d (px)")
    ax6.set_ylabel("distance Z (mm)")
    ax6.set_title("Seed 002 Fig. 6: distance vs disparity, b = 128 mm")
    ax6.legend(fontsize=8)
    ax6.grid(alpha=0.3)
    ax7.set_xlabel("range Z (mm)")
    ax7.set_ylabel("depth error for 1 px disparity error (mm)")
    ax7.set_title("Seed 002 Fig. 7: dZ = Z^2 dd / (f b)")
    ax7.legend(fontsize=8)
    ax7.grid(alpha=0.3)
    return fig6, fig7
