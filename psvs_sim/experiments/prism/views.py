"""Per-pixel exit rays of the prism sensor and the two virtual views that cover them (NumPy only).

Each sensor pixel's back-projected ray is traced through the prism per wavelength
(:func:`psvs_sim.experiments.prism.trace.trace`). A half's rays leave from points spread over its leg
face, so the half is not an exact pinhole; it is rendered by a wide pinhole "virtual view"
placed at the point closest (least squares) to all of its rays and turned to their mean
direction, and every sensor pixel is then mapped to the view pixel its own ray passes
through, at the depth that view's depth image gives (see :mod:`psvs_sim.experiments.prism.sensor`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from psvs_sim.errors import ConfigError
from psvs_sim.geometry import make_pose
from psvs_sim.experiments.prism.trace import LEFT, RIGHT, PrismConfig, trace


@dataclass(frozen=True)
class PrismSensorConfig:
    """The camera (Raspberry Pi V2 of Table 3.2 scaled to ``width`` x ``height``: 62.2 degrees
    horizontal field) and its prism. ``supersample``: virtual-view focal over the sensor's."""

    width: int = 640
    height: int = 480
    hfov_deg: float = 62.2
    prism: PrismConfig = field(default_factory=PrismConfig)
    supersample: float = 1.5
    max_view_px: int = 2400

    def __post_init__(self):
        if not (16 <= int(self.width) <= 4096 and 16 <= int(self.height) <= 4096):
            raise ConfigError(f"sensor size must be 16..4096 px, got {self.width} x {self.height}")
        if not 10.0 <= self.hfov_deg <= 120.0:
            raise ConfigError(f"hfov_deg must be in [10, 120], got {self.hfov_deg}")
        if not 0.5 <= self.supersample <= 4.0:
            raise ConfigError(f"supersample must be in [0.5, 4], got {self.supersample}")

    @property
    def K(self) -> np.ndarray:
        f = 0.5 * self.width / np.tan(np.radians(0.5 * self.hfov_deg))
        return np.array([[f, 0.0, (self.width - 1) / 2.0], [0.0, f, (self.height - 1) / 2.0], [0.0, 0.0, 1.0]])

    def pixel_rays(self, step: int = 1) -> np.ndarray:
        """(H*W, 3) unit back-projected rays of every sensor pixel (row-major); with ``step`` > 1
        every step-th column and row, borders included."""
        K = self.K
        us = np.unique(np.r_[np.arange(0, self.width, step), self.width - 1]).astype(float)
        vs = np.unique(np.r_[np.arange(0, self.height, step), self.height - 1]).astype(float)
        u, v = np.meshgrid(us, vs)
        r = np.column_stack([(u.ravel() - K[0, 2]) / K[0, 0], (v.ravel() - K[1, 2]) / K[1, 1], np.ones(u.size)])
        return r / np.linalg.norm(r, axis=1, keepdims=True)


@dataclass(frozen=True)
class VirtualView:
    """A pinhole view rendering one half: pose ``T_cam_view`` (OpenCV axes), ``K``, size."""

    half: int
    T_cam_view: np.ndarray
    K: np.ndarray
    width: int
    height: int


def closest_point(origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Least-squares point nearest to the lines origin + t direction."""
    P = np.eye(3)[None] - directions[:, :, None] * directions[:, None, :]
    return np.linalg.solve(P.sum(axis=0), np.einsum("nij,nj->i", P, origins))


def _look_rotation(d: np.ndarray) -> np.ndarray:
    """Rotation whose +z is ``d`` and whose +x stays horizontal (in the camera's x-z plane)."""
    z = d / np.linalg.norm(d)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def virtual_views(cfg: PrismSensorConfig, wavelengths_m=(420e-9, 680e-9)) -> dict[int, VirtualView]:
    """The LEFT and RIGHT virtual views covering every exit ray of their half at ``wavelengths_m``."""
    rays = cfg.pixel_rays(step=3)
    f = cfg.supersample * cfg.K[0, 0]
    views = {}
    for h in (LEFT, RIGHT):
        orig, dirs = [], []
        for lam in wavelengths_m:
            res = trace(cfg.prism, rays, lam)
            m = res.half == h
            orig.append(res.origin[m])
            dirs.append(res.direction[m])
        o, d = np.concatenate(orig), np.concatenate(dirs)
        if len(o) < 100:
            raise ConfigError(f"the prism leaves fewer than 100 pixels to the {'left' if h == LEFT else 'right'} half; check its placement")
        c = closest_point(o, d)
        R = _look_rotation(d.mean(axis=0))
        dc = d @ R  # directions in the view frame
        # The far points of the rays fix the extent; the parallax of near scenes is covered by the margin.
        x, y = dc[:, 0] / dc[:, 2], dc[:, 1] / dc[:, 2]
        if np.any(dc[:, 2] < 0.15):
            raise ConfigError("a half's exit rays span more than a pinhole view can cover (prism tilted too far)")
        margin = 12.0
        x0, x1 = x.min() * f - margin, x.max() * f + margin
        y0, y1 = y.min() * f - margin, y.max() * f + margin
        w, hh = int(np.ceil(x1 - x0)) + 1, int(np.ceil(y1 - y0)) + 1
        if max(w, hh) > cfg.max_view_px:
            raise ConfigError(f"virtual view of {w} x {hh} px exceeds max_view_px {cfg.max_view_px}; lower supersample or the sensor size")
        K = np.array([[f, 0.0, -x0], [0.0, f, -y0], [0.0, 0.0, 1.0]])
        views[h] = VirtualView(h, make_pose(R, c), K, w, hh)
    return views


@dataclass
class HalfRays:
    """Exit rays of one half at one wavelength, in that half's view frame: sensor pixel
    indices ``idx`` (flat), origins ``o`` and directions ``d`` (float32, (N, 3))."""

    idx: np.ndarray
    o: np.ndarray
    d: np.ndarray


def half_rays(cfg: PrismSensorConfig, views: dict[int, VirtualView], wavelength_m: float, rays=None) -> dict[int, HalfRays]:
    rays = cfg.pixel_rays() if rays is None else rays
    res = trace(cfg.prism, rays, wavelength_m)
    out = {}
    for h, view in views.items():
        idx = np.flatnonzero(res.half == h)
        R, c = view.T_cam_view[:3, :3], view.T_cam_view[:3, 3]
        out[h] = HalfRays(idx, ((res.origin[idx] - c) @ R).astype(np.float32), (res.direction[idx] @ R).astype(np.float32))
    return out


def view_pixels(view: VirtualView, hr: HalfRays, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """View pixel (u, v) where each ray of ``hr`` meets the surface at view-frame depth ``depth`` (N,)."""
    t = (depth - hr.o[:, 2]) / hr.d[:, 2]
    X = hr.o + t[:, None] * hr.d
    K = view.K
    return (K[0, 0] * X[:, 0] / X[:, 2] + K[0, 2]).astype(np.float32), (K[1, 1] * X[:, 1] / X[:, 2] + K[1, 2]).astype(np.float32)
