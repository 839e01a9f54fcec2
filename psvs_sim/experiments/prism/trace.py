"""The biprism in front of the lens and an exact ray trace through it (thesis Sec. 3.6-3.7).

Prism frame: origin at the centre of the base face (the face toward the lens), +z along
the base normal away from the camera, the apex line along +y at z = h = (W / 2) tan(alpha),
the two legs inclined by the prism angle alpha to the base. For a 45-degree right-angle
prism the base is the hypotenuse (15 mm legs: W = 21.2 mm, h = 10.6 mm) and the apex
angle is 90 degrees. Outward normals of the legs: (+-sin alpha, 0, cos alpha).

A pixel's ray is back-projected from the camera centre (the pinhole of the OpenCV camera
frame ``cam``), refracted into the glass at the base and out of it at a leg (Snell's law
in vector form, so rays with a vertical component are exact too). A ray leaving through the
+x leg belongs to the RIGHT virtual camera: it leaves from x > 0 and is bent toward -x,
so the right half of the sensor sees the left of the scene (the exchange of the thesis).
Rays whose internal angle at a leg exceeds the critical angle are totally reflected and
lost (the dark band along the apex), rays missing the base or the legs are vignetted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from psvs_sim.errors import ConfigError
from psvs_sim.geometry import make_pose, rpy_to_matrix
from psvs_sim.experiments.prism.glass import index_of

#: trace status codes
OK, MISSED, TIR = 0, 1, 2
#: half codes
LEFT, RIGHT = -1, 1


@dataclass(frozen=True)
class PrismConfig:
    """A symmetric biprism (default: the thesis' 45-degree N-BK7 right-angle prism, 15 mm legs,
    Table 3.2) placed ``base_distance_m`` in front of the camera centre. ``offset_m`` (x, y, z)
    moves the prism and ``tilt_deg`` (thx, thy, thz, R = Rz Ry Rx) turns it in the camera
    frame: the thesis' placement was rough, and so may be this one."""

    angle_deg: float = 45.0
    material: object = "N-BK7"  # glass name (Sellmeier) or a fixed index
    base_width_m: float = 0.015 * np.sqrt(2.0)
    length_m: float = 0.015
    base_distance_m: float = 0.004
    offset_m: tuple = (0.0, 0.0, 0.0)
    tilt_deg: tuple = (0.0, 0.0, 0.0)
    _T: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not 0.0 < float(self.angle_deg) < 60.0:
            raise ConfigError(f"PrismConfig.angle_deg must be in (0, 60), got {self.angle_deg!r}")
        for name in ("base_width_m", "length_m", "base_distance_m"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ConfigError(f"PrismConfig.{name} must be a positive finite length, got {v!r}")
        index_of(self.material, 550e-9)  # validates the material
        off = np.asarray(self.offset_m, dtype=float)
        tilt = np.asarray(self.tilt_deg, dtype=float)
        if off.shape != (3,) or tilt.shape != (3,) or not np.all(np.isfinite(off)) or not np.all(np.isfinite(tilt)):
            raise ConfigError("PrismConfig.offset_m and tilt_deg must be 3 finite numbers each")
        T = make_pose(rpy_to_matrix(*np.radians(tilt)), np.array([0.0, 0.0, self.base_distance_m]) + off)
        object.__setattr__(self, "_T", T)

    @property
    def alpha(self) -> float:
        return float(np.radians(self.angle_deg))

    @property
    def height_m(self) -> float:
        return 0.5 * self.base_width_m * np.tan(self.alpha)

    @property
    def T_cam_prism(self) -> np.ndarray:
        return self._T.copy()

    def index(self, wavelength_m: float) -> float:
        return index_of(self.material, wavelength_m)

    def to_dict(self) -> dict:
        return {"angle_deg": float(self.angle_deg), "material": self.material, "base_width_mm": 1e3 * self.base_width_m,
                "length_mm": 1e3 * self.length_m, "base_distance_mm": 1e3 * self.base_distance_m,
                "offset_mm": [1e3 * float(v) for v in self.offset_m], "tilt_deg": [float(v) for v in self.tilt_deg]}


@dataclass
class TraceResult:
    """Rays leaving the prism, in the camera frame: ``origin`` (N, 3) m on a leg face,
    ``direction`` (N, 3) unit, ``half`` (N,) LEFT / RIGHT / 0, ``status`` (N,) OK / MISSED / TIR."""

    origin: np.ndarray
    direction: np.ndarray
    half: np.ndarray
    status: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        return self.status == OK


def refract(d: np.ndarray, normal: np.ndarray, eta: float) -> tuple[np.ndarray, np.ndarray]:
    """Snell's law in vector form: unit rays ``d`` (N, 3) through a surface whose unit
    ``normal`` (N, 3) or (3,) points back toward the incident side; ``eta = n_incident / n_refracted``.
    Returns (refracted unit rays, total-internal-reflection mask)."""
    cos_i = -np.sum(normal * d, axis=-1)
    k = 1.0 - eta**2 * (1.0 - cos_i**2)
    tir = k < 0.0
    t = eta * d + (eta * cos_i - np.sqrt(np.clip(k, 0.0, None)))[:, None] * normal
    return t / np.linalg.norm(t, axis=-1, keepdims=True), tir


def trace(config: PrismConfig, rays_cam: np.ndarray, wavelength_m: float) -> TraceResult:
    """Trace unit back-projected rays ``rays_cam`` (N, 3) from the camera centre through the prism."""
    rays = np.asarray(rays_cam, dtype=float).reshape(-1, 3)
    n = config.index(wavelength_m)
    T = config._T
    R, p = T[:3, :3], T[:3, 3]
    o = -R.T @ p  # camera centre in the prism frame
    d = rays @ R  # = (R^T d^T)^T
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    N = d.shape[0]
    status = np.full(N, OK, dtype=np.int8)
    half = np.zeros(N, dtype=np.int8)
    W2, L2, a = 0.5 * config.base_width_m, 0.5 * config.length_m, config.alpha

    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = -o[2] / d[:, 2]
    p1 = o + s0[:, None] * d
    status[~((d[:, 2] > 0) & (np.abs(p1[:, 0]) <= W2) & (np.abs(p1[:, 1]) <= L2))] = MISSED
    t1, _ = refract(d, np.array([0.0, 0.0, -1.0]), 1.0 / n)

    apex = np.array([0.0, 0.0, config.height_m])
    normals = {RIGHT: np.array([np.sin(a), 0.0, np.cos(a)]), LEFT: np.array([-np.sin(a), 0.0, np.cos(a)])}
    best = np.full(N, np.inf)
    face_n = np.zeros((N, 3))
    for h, nf in normals.items():
        den = t1 @ nf
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (apex - p1) @ nf / den
        take = (den > 0) & (s >= 0) & (s < best)
        best[take] = s[take]
        half[take] = h
        face_n[take] = nf
    p2 = p1 + np.where(np.isfinite(best), best, 0.0)[:, None] * t1
    status[(status == OK) & ~(np.isfinite(best) & (np.abs(p2[:, 1]) <= L2))] = MISSED
    t2, tir = refract(t1, -face_n, n)
    status[(status == OK) & tir] = TIR
    half[status != OK] = 0
    return TraceResult(origin=p2 @ R.T + p, direction=t2 @ R.T, half=half, status=status)
