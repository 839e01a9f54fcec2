"""What each build tolerance costs a PSVS measured with its drawing (the paper's
equations): the sensitivity of the depth error and of the target's pose error to every
scalar tolerance, at depths of 500-1300 mm.

The error of a tolerance value p is E(p): the depth error of a point on the camera's
axis (reconstructed from its exact pixels in the PSVS built with p, with the drawing's
equations), and the pose error (translation, rotation vector) of the LED target facing
the camera there (noise-free pixels, the drawing's model). The target's depth errs less
than the point's: its weighted rigid fit also reads depth from the triangle's size in
the image, which the tolerances barely change. First order: E(p) ~ E(0) + S p with
S = (E(+h) - E(-h)) / 2h, a central difference of the exact model (h: the realistic
value, or a step of its size where that is zero); E(0) is the drawing's own plate model
error, which S leaves out. Checked by simulation: each tolerance alone at its realistic
value gives E(p) - E(0), and the whole realistic preset the total, against S p and its
sum over the tolerances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, theta_u, transform_points
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.projection import project_exact
from psvs_sim.optics.reconstruction import reconstruct
from psvs_sim.perception.pipeline import estimate_from_pixels
from psvs_sim.targets import LedTarget

DEPTHS_M = (0.5, 0.7, 0.9, 1.1, 1.3)


@dataclass(frozen=True)
class Scalar:
    """One scalar tolerance: ``field`` (and ``index`` into it), its display unit and the
    SI value of one display unit, and the finite-difference step used where the
    realistic value is zero (SI)."""

    field: str
    index: int | None
    unit: str
    si_per_unit: float
    step: float

    @property
    def name(self) -> str:
        suffix = {"_tilt_rad": ("about Y", "about u"), "sensor_tilt_rad": ("tau_x", "tau_y"),
                  "lens_distortion": ("k1", "k2", "p1", "p2", "k3")}
        if self.index is None:
            return self.field
        key = self.field if self.field in suffix else "_tilt_rad"
        return f"{self.field} {suffix[key][self.index]}"

    def value(self, config: PSVSConfig) -> float:
        v = getattr(config, self.field)
        return float(v if self.index is None else v[self.index])

    def set(self, config: PSVSConfig, value: float) -> PSVSConfig:
        if self.index is None:
            return config.replace(**{self.field: value})
        v = list(getattr(config, self.field))
        v[self.index] = value
        return config.replace(**{self.field: tuple(v)})


SCALARS = tuple(
    [Scalar(f"{m}_tilt_rad", i, "mrad", 1e-3, 3e-4) for m in ("splitter", "mirror2", "mirror3", "mirror4") for i in (0, 1)]
    + [Scalar(f"mirror{k}_offset_m", None, "mm", 1e-3, 5e-5) for k in (2, 3, 4)]
    + [Scalar("splitter_thickness_error_m", None, "mm", 1e-3, 1e-4)]
    + [Scalar("lens_distortion", i, "1", 1.0, s) for i, s in enumerate((0.05, 0.05, 2e-4, 2e-4, 0.1))]
    + [Scalar("sensor_tilt_rad", i, "mrad", 1e-3, 1e-3) for i in (0, 1)]
)


def errors(config: PSVSConfig, depth_m: float, model=None, target: LedTarget = LedTarget()) -> np.ndarray:
    """(point depth error, target dx, dy, dz [m], target rotation vector [rad]) at
    ``depth_m`` on the axis (see the module docstring), imaged exactly by ``config`` and
    measured with ``model`` (default its drawing, ``config.nominal()``)."""
    model = config.nominal() if model is None else model
    T = make_pose(t=[0.0, 0.0, depth_m])
    axis = project_exact(config, [[0.0, 0.0, depth_m]]).uv
    dz = reconstruct(model, axis[0], axis[1])[0, 2] - depth_m
    uv = project_exact(config, transform_points(T, target.led_positions())).uv
    res = estimate_from_pixels(model, uv, sigma_px=0.05, target=target)
    if not res.found:
        raise InvalidInputError(f"the built PSVS loses the target at {depth_m} m with its drawing's model: {res.reason}")
    return np.r_[dz, res.T_cam_tob[:3, 3] - T[:3, 3], theta_u(res.T_cam_tob[:3, :3])]


def analyse(preset: PSVSConfig, depths_m=DEPTHS_M) -> list[dict]:
    """One row per (tolerance, depth) and a ``total`` row per depth (see the module
    docstring); lengths in mm, angles in deg, tolerance values in their display unit."""
    drawing = preset.nominal()
    built = {}  # each built PSVS once: its projection tables serve every depth
    error = lambda s, p, z: errors(built.setdefault((s.name, p), s.set(drawing, p)), z, drawing)  # noqa: E731
    rows = []
    for z in depths_m:
        e0 = errors(drawing, z, drawing)
        total_first = np.zeros(7)
        for s in SCALARS:
            p = s.value(preset)
            h = abs(p) if p != 0.0 else s.step
            S = (error(s, h, z) - error(s, -h, z)) / (2 * h)
            first = S * p
            total_first += first
            rows.append(_row(s.name, s.unit, z, p / s.si_per_unit, S * s.si_per_unit, first, error(s, p, z) - e0))
        rows.append(_row("total", "", z, float("nan"), np.full(7, np.nan), total_first, errors(preset, z, drawing) - e0))
    return rows


def _row(name, unit, z, value, S, first, simulated) -> dict:
    """A row of :func:`analyse`; undefined values (the total's sensitivities) are None."""
    deg, norm = np.degrees, np.linalg.norm
    row = {
        "tolerance": name, "unit": unit, "depth_mm": z * 1e3, "realistic_value": value,
        "depth_sensitivity_mm_per_unit": float(S[0] * 1e3),
        "depth_first_order_mm": float(first[0] * 1e3), "depth_simulated_mm": float(simulated[0] * 1e3),
        "pose_depth_sensitivity_mm_per_unit": float(S[3] * 1e3),
        "pose_depth_first_order_mm": float(first[3] * 1e3), "pose_depth_simulated_mm": float(simulated[3] * 1e3),
        "pose_translation_first_order_mm": float(norm(first[1:4]) * 1e3), "pose_translation_simulated_mm": float(norm(simulated[1:4]) * 1e3),
        "rotation_sensitivity_deg_per_unit": float(deg(norm(S[4:]))),
        "rotation_first_order_deg": float(deg(norm(first[4:]))), "rotation_simulated_deg": float(deg(norm(simulated[4:]))),
    }
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()}
