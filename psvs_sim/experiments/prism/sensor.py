"""The prism sensor in MuJoCo: two wide virtual views, warped per wavelength to the sensor.

Rendering one frame: each half's virtual view (:mod:`psvs_sim.experiments.prism.views`) renders colour
and depth; for every wavelength of the illumination, every sensor pixel's exit ray is
intersected with the surface the view's depth image shows (fixed-point iteration from a
reference depth: exact for any scene without depth discontinuities along the ray) and the
view's reflectance there is sampled (``cv2.remap``); a colour channel sums its wavelengths
weighted by illumination x channel response (:mod:`psvs_sim.experiments.prism.spectra`). Because the
deviation depends on wavelength, white light smears vertical edges across a channel while
a narrow LED band keeps them sharp (thesis Figs. 3.10-3.17).

The scene is rendered with MuJoCo's lighting off and the materials' emission equal to
their albedo (see :mod:`psvs_sim.experiments.prism.scenes`): the rendered grey level is the surface
reflectance, the illumination is this module's job. A surface's reflectance at a
wavelength is the rendered channel the wavelength belongs to.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from psvs_sim.errors import InvalidInputError, ModelError
from psvs_sim.experiments.prism.spectra import Illumination, channel_weights
from psvs_sim.experiments.prism.trace import LEFT
from psvs_sim.experiments.prism.views import PrismSensorConfig, VirtualView, half_rays, view_pixels, virtual_views
from psvs_sim.sensor.mujoco_camera import add_camera, make_lean

#: Rendered channel used as reflectance for a wavelength (nm bounds of B | G | R).
_CHANNEL_EDGES_NM = (490.0, 575.0)
_DEPTH_ITERATIONS = 3


def remap_flat(image: np.ndarray, u: np.ndarray, v: np.ndarray, border: int, value: float = 0.0,
               interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """``cv2.remap`` of (N,) sample positions (OpenCV maps are limited to 32767 columns)."""
    n = len(u)
    cols = 1024
    rows = -(-n // cols)
    mu = np.full(rows * cols, -1.0, dtype=np.float32)
    mv = np.full(rows * cols, -1.0, dtype=np.float32)
    mu[:n], mv[:n] = u, v
    out = cv2.remap(image, mu.reshape(rows, cols), mv.reshape(rows, cols), interpolation,
                    borderMode=border, borderValue=value)
    return out.ravel()[:n]


def view_name(prefix: str, half: int) -> str:
    return f"{prefix}_{'left' if half == LEFT else 'right'}_view"


def add_prism_sensor(spec: mujoco.MjSpec, body: mujoco.MjsBody, cfg: PrismSensorConfig, T_body_cam: np.ndarray,
                     prefix: str = "prism") -> dict[int, VirtualView]:
    """Add the two virtual views of the prism sensor whose real camera is at ``T_body_cam`` on ``body``."""
    views = virtual_views(cfg)
    for h, v in views.items():
        add_camera(body, view_name(prefix, h), T_body_cam @ v.T_cam_view, v.K, v.width, v.height)
        make_lean(spec, v.width, v.height)
    return views


@dataclass
class PrismFrame:
    image: np.ndarray  # (H, W, 3) uint8 RGB sensor image
    irradiance: np.ndarray  # (H, W, 3) float32 DN before noise and quantisation
    half: np.ndarray  # (H, W) int8: LEFT / RIGHT / 0 (lost) at the illumination's peak wavelength


class PrismCamera:
    """Renders the prism sensor's RGB image from a model holding :func:`add_prism_sensor`.

    ``exposure_dn``: DN of a white surface in the brightest channel; ``effects``: a
    ``psvs_sim.sensor.effects.SensorEffects`` (None: noiseless); ``z_ref_m``: starting
    depth of the per-pixel depth iteration."""

    def __init__(self, model: mujoco.MjModel, cfg: PrismSensorConfig, views: dict[int, VirtualView], prefix: str = "prism",
                 exposure_dn: float = 220.0, effects=None, rng=None, z_ref_m: float = 0.9):
        self.model, self.cfg, self.views = model, cfg, views
        self.exposure_dn, self.effects, self.z_ref_m = float(exposure_dn), effects, float(z_ref_m)
        self._rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._cam = {}
        self._renderers = {}
        for h, v in views.items():
            cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, view_name(prefix, h))
            if cid < 0:
                raise ModelError(f"the model has no camera {view_name(prefix, h)!r}; build it with add_prism_sensor")
            self._cam[h] = cid
            self._renderers[h] = mujoco.Renderer(model, v.height, v.width)
        self._rays = cfg.pixel_rays()
        self._cache: dict[float, dict] = {}

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()

    def _half_rays(self, lam: float):
        key = round(lam * 1e12)
        if key not in self._cache:
            self._cache[key] = half_rays(self.cfg, self.views, lam, self._rays)
        return self._cache[key]

    def _render_views(self, data: mujoco.MjData):
        out = {}
        for h, r in self._renderers.items():
            r.update_scene(data, camera=self._cam[h])
            rgb = r.render().astype(np.float32) / 255.0
            r.enable_depth_rendering()
            r.update_scene(data, camera=self._cam[h])
            depth = r.render().astype(np.float32)
            r.disable_depth_rendering()
            out[h] = (rgb, depth)
        return out

    def sample(self, rendered, lam: float) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Reflectance seen by every sensor pixel of each half at wavelength ``lam``: {half: (flat idx, values)}."""
        ch = 2 if lam * 1e9 < _CHANNEL_EDGES_NM[0] else (1 if lam * 1e9 < _CHANNEL_EDGES_NM[1] else 0)
        out = {}
        for h, hr in self._half_rays(lam).items():
            rgb, depth = rendered[h]
            z = np.full(len(hr.idx), self.z_ref_m, dtype=np.float32)
            for _ in range(_DEPTH_ITERATIONS):
                u, v = view_pixels(self.views[h], hr, z)
                # nearest, not linear: across an object's outline a blend of the two depths
                # would put the ray's surface point in mid-air
                zs = remap_flat(depth, u, v, cv2.BORDER_REPLICATE, interpolation=cv2.INTER_NEAREST)
                z = np.where(np.isfinite(zs) & (zs > 0), zs, z)
            u, v = view_pixels(self.views[h], hr, z)
            vals = remap_flat(np.ascontiguousarray(rgb[:, :, ch]), u, v, cv2.BORDER_CONSTANT)
            out[h] = (hr.idx, vals)
        return out

    def render(self, data: mujoco.MjData, illumination: Illumination) -> PrismFrame:
        if not isinstance(illumination, Illumination):
            raise InvalidInputError(f"illumination must be an Illumination, got {type(illumination).__name__}")
        H, W = self.cfg.height, self.cfg.width
        lams, weights = channel_weights(illumination)
        rendered = self._render_views(data)
        img = np.zeros((3, H * W), dtype=np.float32)
        for k, lam in enumerate(lams):
            for idx, vals in self.sample(rendered, float(lam)).values():
                for c in range(3):
                    img[c, idx] += weights[c, k] * vals
        irr = np.ascontiguousarray(img.reshape(3, H, W).transpose(1, 2, 0)) * np.float32(self.exposure_dn)
        peak = float(lams[np.argmax(weights.max(axis=0))])
        half = np.zeros(H * W, dtype=np.int8)
        for h, hr in self._half_rays(peak).items():
            half[hr.idx] = h
        noisy = irr if self.effects is None or self.effects.is_noiseless else self.effects.apply(irr, self._rng)
        image = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        return PrismFrame(image=image, irradiance=irr, half=half.reshape(H, W))
