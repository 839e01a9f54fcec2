"""The PSVS configuration: physical parameters (SI units) with the paper's values as
defaults, and everything derived from them -- intrinsics, the plate's m and l, the mirror
layout (eqs. 2-4) and the two virtual cameras.

Frame: the real camera's OpenCV frame (origin O, +Z optical axis, +X right, +Y down).
The beam splitter (1) crosses the axis at Z = ``splitter_distance_m`` with unit normal
(1, 0, 1)/sqrt(2) and reflects the axis to -X, toward mirror (2) at X = -b/2; two
reflections in parallel mirrors are a pure translation, so the reflected (``left``) view
is the real camera moved to O1 = (-b/2, 0, -b/2). The transmitted (``right``) view crosses
the splitter plate (displacement m toward +X, apparent-centre shift l toward the scene),
then mirror (3) on the axis at Z = ``mirror3_distance_m`` and mirror (4) at
X = b/2 + delta (delta = 0 in case 1, delta = l in case 2): translation
(b/2 + delta, 0, -b/2 - delta). Hence O2 = (b/2 + m, 0, -b/2 + l) in case 1 and
O2 = (b/2 + m + l, 0, -b/2) in case 2 (paper Section III).

Defaults and why:
* pixel pitch 10 um: the paper's Pulnix cameras are 1/2-inch CCDs, whose active area is
  6.4 x 4.8 mm; digitised at 640 x 480 that is a 10 um square pixel. f = 16.276 mm is then
  1627.6 px and the horizontal field of view 2a = 22.25 deg.
* plate: 3 mm of BK7, n_d = 1.5168 (a common 50 % plate beam splitter).
* case 2: its two centres share Z, so corresponding points lie on the same scan line
  (exact epipolar geometry of the pinhole model, eqs. 17-19); case 1 is the paper's
  simpler prototype with the vertical disparity of eq. 16. The real (exactly projected)
  plate still leaves a small vertical disparity in case 2, because its sagittal focus
  (0.99 mm) differs from the l the mirrors were set for: up to 0.23 px at 400 mm and
  0.10 px at 1300 mm with "fit", 0.05 px with "eq11" (whose l is nearer the sagittal
  focus) -- matchers need a scan-line tolerance of a few tenths of a pixel.
* centre_model "fit": the right view's optical centre is the least-squares convergence
  point of the exact exit rays of the image's pixels through the plate -- the best
  single-centre (pinhole) model of the astigmatic plate, which is what a calibration of
  the real device finds. "eq11" uses the paper's first-order l (eq. 11) and m (eq. 10).
  In case 2 the model also decides the build: mirrors (3)-(4) are set b/2 + l apart with
  the model's l. Measured (tests/optics/test_model_error.py, ``python -m
  psvs_sim.optics.model_error``): "fit" reconstructs exact projections about twice as
  accurately as "eq11" at every depth from 400 to 1300 mm (case 2: 0.42 vs 0.84 mm at
  400 mm, 1.16 vs 2.41 mm at 1300 mm, largest 3-D error).
* build tolerances (all zero: the PSVS as drawn, the paper's model): each mirror's tilt
  about two axes and its position error along its normal, the splitter's tilt and
  thickness error, the lens's distortion (OpenCV's k1, k2, p1, p2, k3) and the sensor's
  tilt (OpenCV's tau_x, tau_y). The virtual cameras are then derived by reflecting the
  camera through the mirror planes as built (:mod:`psvs_sim.optics.tolerances`), the lens
  model is :mod:`psvs_sim.optics.lens`; :meth:`PSVSConfig.realistic` gives the values a
  careful builder reaches and :meth:`PSVSConfig.nominal` the drawing of a built PSVS. The
  mirror sizes and the case-2 mirror spacing stay the drawing's (the builder builds to it).
* T_flange_cam: camera optical frame parallel to the flange frame, optical centre 0.10 m
  ahead of the flange along flange +z (the housing sits between flange and lens).
* housing: splitter 40 mm and mirror (3) 75 mm ahead of O; each mirror is sized by
  eqs. 2-4 for the field of view 2a plus a 2 mm margin on every side (which covers the
  rays' displacement m); the plate is wider still by the rays' sideways travel inside
  the glass, so that the default mirrors serve every pixel of the image.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from psvs_sim.errors import ConfigError, FileFormatError, PsvsSimError
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.optics import kernel_terms, lens, mirrors, refraction, tolerances

SCHEMA = "psvs_sim.psvs_config"
#: v2 adds the build tolerances; a v1 file is a PSVS as drawn (every tolerance zero).
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
CASES = (1, 2)
CENTRE_MODELS = ("fit", "eq11")

#: angle between the optical axis and every mirror (and incidence angle on the plate)
PHI = math.pi / 4
N_SPLITTER = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)  # splitter (1) and mirror (2)
N_RIGHT = np.array([-1.0, 0.0, 1.0]) / math.sqrt(2.0)  # mirrors (3) and (4)
_U_SPLITTER = np.array([1.0, 0.0, -1.0]) / math.sqrt(2.0)  # in-plane axis of (1), (2): +u toward the camera
_U_RIGHT = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)  # in-plane axis of (3), (4): +u away from the camera

_DEFAULT_T_FLANGE_CAM = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.10), (0.0, 0.0, 0.0, 1.0))

UNITS = {
    "baseline_m": "m",
    "focal_length_m": "m",
    "pixel_pitch_m": "m",
    "principal_point_px": "px",
    "plate_thickness_m": "m",
    "T_flange_cam": "m (4x4 homogeneous transform)",
    "fov_rad": "rad",
    "splitter_distance_m": "m",
    "mirror3_distance_m": "m",
    "mirror_margin_m": "m",
    "*_tilt_rad": "rad (about the camera's +Y axis, then the mirror's in-plane axis; sensor: OpenCV's tau_x, tau_y)",
    "*_offset_m": "m (along the mirror's nominal normal)",
    "splitter_thickness_error_m": "m",
    "lens_distortion": "OpenCV's k1, k2, p1, p2, k3 (normalised image coordinates, dimensionless)",
}

#: The tolerance fields and their values in the PSVS as drawn.
TOLERANCES = {
    "mirror2_tilt_rad": (0.0, 0.0), "mirror3_tilt_rad": (0.0, 0.0), "mirror4_tilt_rad": (0.0, 0.0),
    "splitter_tilt_rad": (0.0, 0.0), "mirror2_offset_m": 0.0, "mirror3_offset_m": 0.0, "mirror4_offset_m": 0.0,
    "splitter_thickness_error_m": 0.0, "lens_distortion": (0.0, 0.0, 0.0, 0.0, 0.0), "sensor_tilt_rad": (0.0, 0.0),
}
_LENS_FIELDS = ("lens_distortion", "sensor_tilt_rad")
_VIEW_FIELDS = {"left": ("splitter_tilt_rad", "mirror2_tilt_rad", "mirror2_offset_m"),
                "right": ("splitter_tilt_rad", "splitter_thickness_error_m", "mirror3_tilt_rad", "mirror4_tilt_rad",
                          "mirror3_offset_m", "mirror4_offset_m")}
#: Largest mirror or sensor tilt accepted (rad): 3 deg, far beyond any build error.
MAX_TILT_RAD = math.radians(3.0)
#: Depths (m) at which a point on the camera's axis must be seen in both views.
COMMON_VIEW_DEPTHS_M = (0.5, 1.0, 2.0)


class Mirror(NamedTuple):
    """A rectangular mirror face. ``centre`` is where the optical axis of its view meets it
    (point B of Fig. 3), in the camera frame; ``normal`` its unit normal, ``axis_u`` the
    in-plane axis in the figure's plane; the face spans u in [u_min, u_max] along
    ``axis_u`` and |Y| <= half_height. ``ob`` is the optical path from O to B (unfolded,
    the mirror sits on the real axis at Z = ob). ``thickness`` > 0 only for the splitter."""

    name: str
    centre: np.ndarray
    normal: np.ndarray
    axis_u: np.ndarray
    u_min: float
    u_max: float
    half_height: float
    ob: float
    thickness: float


#: No length of a PSVS (baseline, plate, mirror distances) comes near this; a larger value is a
#: typo or a hostile file, and would overflow the layout's arithmetic.
MAX_LENGTH_M = 10.0


@dataclass(frozen=True, eq=False)
class PSVSConfig:
    """Physical parameters of a PSVS (SI units). See the module docstring for the frame,
    the defaults and the two construction cases."""

    baseline_m: float = 0.100
    k: float = 0.5
    focal_length_m: float = 0.016276
    width_px: int = 640
    height_px: int = 480
    pixel_pitch_m: float = 10.0e-6
    principal_point_px: tuple[float, float] | None = None
    plate_thickness_m: float = 0.003
    plate_index: float = 1.5168
    case: int = 2
    centre_model: str = "fit"
    T_flange_cam: np.ndarray = field(default_factory=lambda: np.array(_DEFAULT_T_FLANGE_CAM))
    fov_rad: float | None = None
    splitter_distance_m: float = 0.040
    mirror3_distance_m: float = 0.075
    mirror_margin_m: float = 0.002
    mirror2_tilt_rad: tuple[float, float] = (0.0, 0.0)
    mirror3_tilt_rad: tuple[float, float] = (0.0, 0.0)
    mirror4_tilt_rad: tuple[float, float] = (0.0, 0.0)
    splitter_tilt_rad: tuple[float, float] = (0.0, 0.0)
    mirror2_offset_m: float = 0.0
    mirror3_offset_m: float = 0.0
    mirror4_offset_m: float = 0.0
    splitter_thickness_error_m: float = 0.0
    lens_distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    sensor_tilt_rad: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def realistic(cls, **changes) -> "PSVSConfig":
        """The paper's PSVS as a careful builder makes it (``changes`` override fields):

        * mirror and splitter tilts of 0.2-0.5 mrad (40-100 arcsec): the flatness and
          parallelism of a machined mirror seat, 0.01-0.02 mm across a 40-50 mm mirror,
          without an adjustable mount;
        * mirror positions within 0.05 mm along their normals (a fine machining tolerance,
          ISO 2768-f is +-0.05 mm below 6 mm and +-0.15 mm to 120 mm: a careful builder
          measures and shims);
        * the splitter plate 0.1 mm thicker than drawn: catalogue plate beam splitters are
          specified to +-0.1 to +-0.2 mm;
        * lens distortion k1 = -0.08, k2 = 0.1, p1 = 2e-4, p2 = -1e-4: about -0.5 % barrel
          at the corner of a 1/2-inch sensor (r = 0.25), what machine-vision 16 mm C-mount
          lenses specify (< 0.5-1 %), and decentring terms of the size calibrations of such
          lenses report;
        * sensor tilt 1.5 / -1.0 mrad (0.09 / 0.06 deg): well within the +-0.5 to +-1 deg die
          tilt that sensor data sheets allow, as an actively aligned camera reaches.
        """
        values = dict(
            mirror2_tilt_rad=(4.0e-4, -3.0e-4), mirror3_tilt_rad=(-3.0e-4, 2.0e-4), mirror4_tilt_rad=(5.0e-4, 3.0e-4),
            splitter_tilt_rad=(2.0e-4, -2.0e-4), mirror2_offset_m=5.0e-5, mirror3_offset_m=-4.0e-5, mirror4_offset_m=3.0e-5,
            splitter_thickness_error_m=1.0e-4, lens_distortion=(-0.08, 0.1, 2.0e-4, -1.0e-4, 0.0),
            sensor_tilt_rad=(1.5e-3, -1.0e-3),
        )
        values.update(changes)
        return cls(**values)

    # ------------------------------------------------------------------ validation
    def __post_init__(self):
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen)
        for name in ("baseline_m", "focal_length_m", "pixel_pitch_m", "splitter_distance_m", "mirror3_distance_m"):
            set_(name, self._number(name, lo=0.0, strict=True, hi=MAX_LENGTH_M))
        for name in ("plate_thickness_m", "mirror_margin_m"):
            set_(name, self._number(name, lo=0.0, strict=False, hi=MAX_LENGTH_M))
        k = self._number("k")
        if not 0.0 < k < 1.0:
            raise ConfigError(f"PSVSConfig.k must lie in the open interval (0, 1) (beam-splitter ratio of eq. 1), got {k}")
        set_("k", k)
        n = self._number("plate_index")
        if n < 1.0:
            raise ConfigError(f"PSVSConfig.plate_index must be >= 1 (refractive index in air), got {n}")
        set_("plate_index", n)
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 2 <= v <= 100_000:
                raise ConfigError(f"PSVSConfig.{name} must be an integer in [2, 100000], got {v!r}")
            set_(name, int(v))
        if isinstance(self.case, bool) or self.case not in CASES:
            raise ConfigError(f"PSVSConfig.case must be 1 or 2 (construction case of Section III), got {self.case!r}")
        set_("case", int(self.case))
        if self.centre_model not in CENTRE_MODELS:
            raise ConfigError(f"PSVSConfig.centre_model must be one of {CENTRE_MODELS}, got {self.centre_model!r}")
        if self.principal_point_px is not None:
            pp = self._array("principal_point_px", (2,))
            set_("principal_point_px", (float(pp[0]), float(pp[1])))
        T = self._array("T_flange_cam", (4, 4))
        R = T[:3, :3]
        if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ConfigError("PSVSConfig.T_flange_cam must be a rigid 4x4 transform (proper rotation, last row 0 0 0 1)")
        T = T.copy()
        T.setflags(write=False)
        set_("T_flange_cam", T)
        if self.fov_rad is not None:
            fov = self._number("fov_rad")
            if not 0.0 < fov < math.pi / 2:
                raise ConfigError(
                    f"PSVSConfig.fov_rad = {math.degrees(fov):.3f} deg: 45-degree mirrors serve a field of view 2a "
                    "only below 90 deg (eq. 3 diverges at a = 45 deg)"
                )
            set_("fov_rad", fov)
        elif not self.half_fov_rad < PHI:
            raise ConfigError(
                f"the camera's horizontal field of view {math.degrees(2 * self.half_fov_rad):.2f} deg "
                "(from width_px, pixel_pitch_m, focal_length_m) is one 45-degree mirrors cannot serve (must be < 90 deg)"
            )
        self._check_layout()
        self._check_tolerances()

    def _check_tolerances(self) -> None:
        """Tolerances must be finite, tilts below ``MAX_TILT_RAD``, the built plate of
        non-negative thickness, the lens one-to-one over the sensor, and the two views must
        still share a field of view."""
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen)
        for name, default in TOLERANCES.items():
            if isinstance(default, tuple):
                arr = self._array(name, (len(default),))
                if name.endswith("_tilt_rad") and np.abs(arr).max() > MAX_TILT_RAD:
                    raise ConfigError(f"PSVSConfig.{name} = {arr.tolist()} rad: a tilt above {MAX_TILT_RAD:.4f} rad (3 deg) "
                                      "is not a build tolerance")
                set_(name, tuple(float(x) for x in arr))
            else:
                set_(name, self._number(name))
        if self.plate_thickness_m + self.splitter_thickness_error_m < 0.0:
            raise ConfigError(f"PSVSConfig.splitter_thickness_error_m = {self.splitter_thickness_error_m} m makes the "
                              f"{self.plate_thickness_m} m plate thinner than nothing")
        if self.has_lens_model:
            corner = math.hypot(*(max(c, s - 1 - c) + 0.5 for c, s in zip(self.principal_point, (self.width_px, self.height_px))))
            fold = lens.radial_fold(self.lens_distortion, corner / self.f_px)
            if fold is not None:
                raise ConfigError(
                    f"PSVSConfig.lens_distortion = {list(self.lens_distortion)} folds the image: the radial map "
                    f"r (1 + k1 r^2 + k2 r^4 + k3 r^6) stops increasing at normalised radius {fold:.4f}, inside the "
                    f"sensor's corner (radius {corner / self.f_px:.4f}), so two rays would land on one pixel")
        if self.has_tolerances:
            self._check_common_view()

    def _check_common_view(self) -> None:
        """A point on the camera's axis at each of ``COMMON_VIEW_DEPTHS_M`` must project
        onto the sensor in both virtual pinholes."""
        W, H = self.width_px, self.height_px
        for view, T in self.virtual_camera_poses().items():
            for z in COMMON_VIEW_DEPTHS_M:
                p = T[:3, :3].T @ (np.array([0.0, 0.0, z]) - T[:3, 3])
                u, v = (self.K @ p)[:2] / p[2] if p[2] > 0 else (math.inf, math.inf)
                if not (-0.5 <= u <= W - 0.5 and -0.5 <= v <= H - 0.5):
                    fields = ", ".join(f"{n}={getattr(self, n)}" for n in _VIEW_FIELDS[view] if getattr(self, n) != TOLERANCES[n])
                    raise ConfigError(
                        f"PSVSConfig tolerances {fields or '(none)'} turn the {view} view away from the other: the point on "
                        f"the camera axis at {z} m lands at pixel ({u:.1f}, {v:.1f}), off the {W} x {H} sensor, so the two "
                        "views no longer share a field of view")

    def _number(self, name: str, lo: float | None = None, strict: bool = True, hi: float | None = None) -> float:
        v = getattr(self, name)
        if isinstance(v, bool):
            raise ConfigError(f"PSVSConfig.{name} must be a number, got {v!r}")
        try:
            x = float(v)
        except (TypeError, ValueError, OverflowError):  # OverflowError: a JSON integer beyond any float
            raise ConfigError(f"PSVSConfig.{name} must be a number, got {repr(v):.40}") from None
        if not math.isfinite(x):
            raise ConfigError(f"PSVSConfig.{name} must be finite, got {x}")
        if lo is not None and (x <= lo if strict else x < lo):
            raise ConfigError(f"PSVSConfig.{name} must be {'>' if strict else '>='} {lo}, got {x}")
        if hi is not None and x > hi:
            raise ConfigError(f"PSVSConfig.{name} must be at most {hi:g} (a length of a hand-held sensor), got {x:g}")
        return x

    def _array(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        try:
            arr = np.array(getattr(self, name), dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"PSVSConfig.{name} must be numeric with shape {shape}") from None
        if arr.shape != shape:
            raise ConfigError(f"PSVSConfig.{name} must have shape {shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"PSVSConfig.{name} has a non-finite entry (NaN or inf)")
        return arr

    def _check_layout(self) -> None:
        """The mirrors sized for the field of view must fit in the housing without
        overlapping each other or blocking the other view (Fig. 1)."""
        m1, m2, m3, m4 = self.mirrors
        x_extent = lambda mr, u: mr.centre[0] + u * mr.axis_u[0]  # noqa: E731
        z_extent = lambda mr, u: mr.centre[2] + u * mr.axis_u[2]  # noqa: E731
        what = f"with baseline_m={self.baseline_m}, field of view 2a={math.degrees(2 * self.system_half_fov_rad):.2f} deg"
        if z_extent(m1, m1.u_max) <= 0.0:
            raise ConfigError(f"PSVSConfig.splitter_distance_m={self.splitter_distance_m} is too short: the splitter sized {what} reaches behind the camera's optical centre")
        if x_extent(m2, m2.u_max) >= x_extent(m1, m1.u_min):
            raise ConfigError(f"PSVSConfig.baseline_m={self.baseline_m} is too short for the field of view: mirrors (1) and (2) sized {what} overlap")
        splitter_front = z_extent(m1, m1.u_min) + self.plate_thickness_m * N_SPLITTER[2]
        if z_extent(m3, m3.u_min) <= splitter_front:
            raise ConfigError(
                f"PSVSConfig.mirror3_distance_m={self.mirror3_distance_m} is too short: mirror (3) sized {what} "
                f"overlaps the splitter (which reaches Z = {splitter_front:.4f} m)"
            )
        # The reflected view's scene rays pass beside mirror (3) on their way out of the housing.
        left_edge_x = -self.baseline_m / 2 + math.tan(self.system_half_fov_rad) * (self.housing_front_m + self.baseline_m / 2)
        if left_edge_x >= x_extent(m3, m3.u_min):
            raise ConfigError(
                f"PSVSConfig.mirror3_distance_m={self.mirror3_distance_m} is too long (or baseline_m too short): "
                f"mirror (3) sized {what} blocks the reflected view"
            )

    # ------------------------------------------------------------------ intrinsics
    @cached_property
    def f_px(self) -> float:
        """Focal length in pixels (square pixels)."""
        return self.focal_length_m / self.pixel_pitch_m

    @cached_property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy): the configured principal point or the image centre ((W-1)/2, (H-1)/2)."""
        if self.principal_point_px is not None:
            return self.principal_point_px
        return ((self.width_px - 1) / 2.0, (self.height_px - 1) / 2.0)

    @cached_property
    def K(self) -> np.ndarray:
        """3x3 OpenCV intrinsic matrix, shared by the real and both virtual cameras."""
        cx, cy = self.principal_point
        K = np.array([[self.f_px, 0.0, cx], [0.0, self.f_px, cy], [0.0, 0.0, 1.0]])
        K.setflags(write=False)
        return K

    @cached_property
    def half_fov_rad(self) -> float:
        """Half the real camera's horizontal field of view, atan(W pitch / (2 f))."""
        return math.atan(self.width_px * self.pixel_pitch_m / (2.0 * self.focal_length_m))

    @cached_property
    def system_half_fov_rad(self) -> float:
        """The paper's a: half the field of view 2a the mirrors are sized for
        (``fov_rad`` / 2, or the camera's horizontal half field of view). A smaller 2a than
        the camera's vignettes the image's sides (projection reports them not visible)."""
        return self.fov_rad / 2.0 if self.fov_rad is not None else self.half_fov_rad

    # ------------------------------------------------------------------ refraction
    @cached_property
    def m_m(self) -> float:
        """Lateral displacement m of the axial ray by the plate, eq. 10."""
        return refraction.lateral_displacement(self.plate_thickness_m, PHI, self.plate_index)

    @cached_property
    def l_m(self) -> float:
        """Shift l of the right view's optical centre toward the scene, eq. 11 (first order)."""
        return refraction.axial_shift_eq11(self.plate_thickness_m, PHI, self.plate_index)

    @cached_property
    def centre_shift_fit_m(self) -> np.ndarray:
        """(dx, dy, dz): least-squares convergence point of the exit rays through the plate
        of a 17 x 13 grid of pixels spanning the image (dy = 0 by symmetry)."""
        cx, cy = self.principal_point
        u, v = np.meshgrid(np.linspace(0.0, self.width_px - 1, 17), np.linspace(0.0, self.height_px - 1, 13))
        rays = np.column_stack([(u.ravel() - cx) / self.f_px, (v.ravel() - cy) / self.f_px, np.ones(u.size)])
        front = (0.0, 0.0, self.splitter_distance_m)
        _, exit_, _ = refraction.trace_plate(rays, N_SPLITTER, self.plate_thickness_m, self.plate_index, front)
        shift = refraction.convergence_point(exit_, rays)
        shift.setflags(write=False)
        return shift

    @cached_property
    def l_fit_m(self) -> float:
        """Shift of the right optical centre along Z from the least-squares fit."""
        return float(self.centre_shift_fit_m[2])

    @cached_property
    def plate_centre_shift_m(self) -> tuple[float, float]:
        """(dx, dz) of the right optical centre caused by the plate, per ``centre_model``."""
        if self.centre_model == "eq11":
            return (self.m_m, self.l_m)
        return (float(self.centre_shift_fit_m[0]), self.l_fit_m)

    @cached_property
    def right_mirror_offset_m(self) -> float:
        """delta: mirrors (3)-(4) are b/2 + delta apart; 0 in case 1, the model's l in case 2."""
        return 0.0 if self.case == 1 else self.plate_centre_shift_m[1]

    # ------------------------------------------------------------------ tolerances
    @cached_property
    def has_tolerances(self) -> bool:
        """Whether any mirror, splitter or plate tolerance is non-zero (the virtual cameras
        are then no longer the drawing's pure translations)."""
        return any(getattr(self, n) != TOLERANCES[n] for n in TOLERANCES if n not in _LENS_FIELDS)

    @cached_property
    def has_lens_model(self) -> bool:
        """Whether the lens distorts or the sensor is tilted."""
        return any(getattr(self, n) != TOLERANCES[n] for n in _LENS_FIELDS)

    @property
    def is_ideal(self) -> bool:
        """True for the PSVS as drawn: every tolerance zero, the paper's equations hold."""
        return not (self.has_tolerances or self.has_lens_model)

    def nominal(self) -> "PSVSConfig":
        """The drawing of this PSVS: the same design with every tolerance zero."""
        return self if self.is_ideal else self.replace(**TOLERANCES)

    def tolerance_values(self) -> dict:
        """The tolerance fields and their values (SI, as the fields)."""
        return {n: getattr(self, n) for n in TOLERANCES}

    @cached_property
    def opencv_distortion(self) -> np.ndarray:
        """The lens and sensor tilt as OpenCV's 14 distortion coefficients."""
        return lens.opencv_coefficients(self.lens_distortion, self.sensor_tilt_rad)

    @cached_property
    def sensor_tilt_matrix(self) -> np.ndarray:
        """OpenCV's tilted-sensor homography of ``sensor_tilt_rad`` (:func:`lens.tilt_matrix`)."""
        return lens.tilt_matrix(*self.sensor_tilt_rad)

    @cached_property
    def plate_normal(self) -> np.ndarray:
        """Unit normal of the splitter plate as built."""
        return tolerances.tilted_normal(N_SPLITTER, _U_SPLITTER, self.splitter_tilt_rad)

    @cached_property
    def plate_thickness_built_m(self) -> float:
        """Thickness of the splitter plate as built."""
        return self.plate_thickness_m + self.splitter_thickness_error_m

    @cached_property
    def unfolding(self) -> dict[str, np.ndarray]:
        """{"left": S1 S2, "right": S3 S4}: the 4x4 rigid motions that unfold each view
        through its two mirrors as built (:func:`tolerances.unfolding`); the right one
        stops before the plate."""
        m1, m2, m3, m4 = self.mirrors
        plane = lambda mr, tilt, offset: tolerances.mirror_plane(mr.normal, mr.axis_u, mr.centre, tilt, offset)  # noqa: E731
        return {
            "left": tolerances.unfolding((self.plate_normal, m1.centre), plane(m2, self.mirror2_tilt_rad, self.mirror2_offset_m)),
            "right": tolerances.unfolding(plane(m3, self.mirror3_tilt_rad, self.mirror3_offset_m),
                                          plane(m4, self.mirror4_tilt_rad, self.mirror4_offset_m)),
        }

    @cached_property
    def built_plate_shift_m(self) -> np.ndarray:
        """(dx, dy, dz) of the right view's apparent centre by the plate as built, in the
        unfolded frame: ``plate_centre_shift_m`` (per ``centre_model``) when the plate is as
        drawn, else the least-squares convergence point of the rays through the built plate."""
        if self.splitter_tilt_rad == (0.0, 0.0) and self.splitter_thickness_error_m == 0.0:
            dx, dz = self.plate_centre_shift_m
            return np.array([dx, 0.0, dz])
        cx, cy = self.principal_point
        u, v = np.meshgrid(np.linspace(0.0, self.width_px - 1, 17), np.linspace(0.0, self.height_px - 1, 13))
        rays = np.column_stack([(u.ravel() - cx) / self.f_px, (v.ravel() - cy) / self.f_px, np.ones(u.size)])
        _, exit_, _ = refraction.trace_plate(rays, self.plate_normal, self.plate_thickness_built_m, self.plate_index,
                                             (0.0, 0.0, self.splitter_distance_m))
        return refraction.convergence_point(exit_, rays)

    # ------------------------------------------------------------------ virtual cameras
    @cached_property
    def left_translation_m(self) -> np.ndarray:
        """Translation of the reflected view by mirrors (1)-(2): O1 = (-b/2, 0, -b/2)."""
        return np.array([-self.baseline_m / 2, 0.0, -self.baseline_m / 2])

    @cached_property
    def right_translation_m(self) -> np.ndarray:
        """Translation of the transmitted view by mirrors (3)-(4) alone (no plate)."""
        s = self.baseline_m / 2 + self.right_mirror_offset_m
        return np.array([s, 0.0, -s])

    @cached_property
    def centres_m(self) -> dict[str, np.ndarray]:
        """Virtual optical centres O1 (``left``) and O2 (``right``) in the camera frame."""
        if self.has_tolerances:
            return {view: T[:3, 3].copy() for view, T in self.virtual_camera_poses().items()}
        dx, dz = self.plate_centre_shift_m
        return {"left": self.left_translation_m, "right": self.right_translation_m + np.array([dx, 0.0, dz])}

    def virtual_camera_poses(self) -> dict[str, np.ndarray]:
        """{"left": T_cam_left, "right": T_cam_right}: 4x4 poses of the virtual cameras in
        the camera frame, with the real camera's intrinsics K. As drawn: pure translations.
        Built: T_cam_view = A^-1 of the view's unfolding (:attr:`unfolding`), the right one
        moved by the plate's apparent-centre shift in the unfolded frame."""
        out = {}
        if self.has_tolerances:
            out["left"] = np.linalg.inv(self.unfolding["left"])
            shift = np.eye(4)
            shift[:3, 3] = self.built_plate_shift_m
            out["right"] = np.linalg.inv(self.unfolding["right"]) @ shift
            return out
        for view, c in self.centres_m.items():
            T = np.eye(4)
            T[:3, 3] = c
            out[view] = T
        return out

    @cached_property
    def effective_baseline_m(self) -> float:
        """Distance along X between the virtual centres: b + m (case 1), b + m + l (case 2)."""
        return float(self.centres_m["right"][0] - self.centres_m["left"][0])

    # ------------------------------------------------------------------ mirrors and housing
    @cached_property
    def mirrors(self) -> tuple[Mirror, Mirror, Mirror, Mirror]:
        """The splitter (1) and mirrors (2), (3), (4), sized by eqs. 2-4 for the field of
        view 2a plus ``mirror_margin_m``. Height: eq. 4 (2 OB tan a), enlarged where the far
        end of a 45-degree mirror must still catch the image's corner rays."""
        a = self.system_half_fov_rad
        tan_av = math.tan(a) * self.height_px / self.width_px
        b2, zs, z3, dlt, mg = self.baseline_m / 2, self.splitter_distance_m, self.mirror3_distance_m, self.right_mirror_offset_m, self.mirror_margin_m
        out = []
        for name, centre, normal, axis_u, ob, far_positive, thick in (
            ("splitter", (0.0, 0.0, zs), N_SPLITTER, _U_SPLITTER, zs, False, self.plate_thickness_m),
            ("mirror2", (-b2, 0.0, zs), N_SPLITTER, _U_SPLITTER, zs + b2, False, 0.0),
            ("mirror3", (0.0, 0.0, z3), N_RIGHT, _U_RIGHT, z3, True, 0.0),
            ("mirror4", (b2 + dlt, 0.0, z3), N_RIGHT, _U_RIGHT, z3 + b2 + dlt, True, 0.0),
        ):
            ab, bc = mirrors.mirror_segments(ob, a, PHI)  # AB: the part receding from the camera
            half_h = max(mirrors.mirror_length_90(ob, a) / 2, ob * tan_av / (1.0 - math.tan(a))) + mg
            # The plate also spans the rays' sideways travel inside the glass (<= d tan theta_r).
            ext = mg + thick * self._max_tan_theta_r
            u_min, u_max = (-(bc + ext), ab + ext) if far_positive else (-(ab + ext), bc + ext)
            out.append(Mirror(name, np.array(centre), normal, axis_u, u_min, u_max, half_h, ob, thick))
        return tuple(out)

    @cached_property
    def _max_tan_theta_r(self) -> float:
        """tan of the largest refraction angle in the plate, at incidence 45 deg + a."""
        return math.tan(math.asin(math.sin(PHI + self.system_half_fov_rad) / self.plate_index))

    @cached_property
    def housing_front_m(self) -> float:
        """Z of the front of the PSVS housing (the foremost mirror edge); scene points must lie beyond it."""
        return float(max(mr.centre[2] + max(mr.u_min * mr.axis_u[2], mr.u_max * mr.axis_u[2]) for mr in self.mirrors))

    @cached_property
    def min_common_view_m(self) -> float:
        """Eq. 5 for the system's field of view (no refraction): b / (2 tan a) - b / 2."""
        return mirrors.min_common_view_distance(self.baseline_m, self.system_half_fov_rad)

    # ------------------------------------------------------------------ what the compiled kernels take
    @cached_property
    def kernel_K(self) -> np.ndarray:
        """:attr:`K` as a writable C-contiguous float64 copy, which the kernels only read: one
        compiled signature whatever the flags of :attr:`K` (Numba types read-only arrays apart)."""
        return np.array(self.K, dtype=np.float64, order="C")

    @cached_property
    def pair_terms(self) -> kernel_terms.PairTerms:
        """(f, cx, cy, b, B, l) of the reconstruction kernels (:func:`kernel_terms.pair_terms`)."""
        return kernel_terms.pair_terms(self)

    @cached_property
    def projection_tables(self) -> kernel_terms.ProjectionTables:
        """Constants of the exact and pinhole projections (:func:`kernel_terms.projection_tables`)."""
        return kernel_terms.projection_tables(self)

    # ------------------------------------------------------------------ files and copies
    def replace(self, **changes) -> "PSVSConfig":
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as JSON-ready values (SI units; keys as the field names)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["T_flange_cam"] = self.T_flange_cam.tolist()
        d["principal_point_px"] = None if self.principal_point_px is None else list(self.principal_point_px)
        for name, default in TOLERANCES.items():
            if isinstance(default, tuple):
                d[name] = list(d[name])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PSVSConfig":
        """Build from :meth:`to_dict` output: every field must be there (a file that silently
        took a default for a forgotten field would describe another sensor), none unknown;
        either is a ConfigError naming the fields. ``PSVSConfig(**changes)`` takes defaults."""
        if not isinstance(d, dict):
            raise ConfigError(f"a PSVS configuration must be a mapping, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names, key=str)
        if unknown:
            raise ConfigError(f"unknown PSVSConfig field(s) {unknown}; known: {sorted(names)}")
        missing = sorted(names - set(d))
        if missing:
            raise ConfigError(f"PSVSConfig field(s) {missing} missing (a configuration record carries every field)")
        return cls(**d)

    def derived(self) -> dict:
        """Derived geometry for reports and third-party checks (SI units): intrinsics,
        virtual centres, m, l (eq. 11 and fit), effective baseline, mirrors, eq. 5."""
        return {
            "K": self.K.tolist(),
            "f_px": self.f_px,
            "half_fov_rad": self.half_fov_rad,
            "system_half_fov_rad": self.system_half_fov_rad,
            "m_m": self.m_m,
            "l_eq11_m": self.l_m,
            "l_fit_m": self.l_fit_m,
            "centre_shift_fit_m": self.centre_shift_fit_m.tolist(),
            "right_mirror_offset_m": self.right_mirror_offset_m,
            "centres_m": {k: v.tolist() for k, v in self.centres_m.items()},
            "virtual_camera_poses": {k: v.tolist() for k, v in self.virtual_camera_poses().items()},
            "effective_baseline_m": self.effective_baseline_m,
            "housing_front_m": self.housing_front_m,
            "min_common_view_m": self.min_common_view_m,
            "mirrors": [
                {"name": mr.name, "centre_m": mr.centre.tolist(), "normal": mr.normal.tolist(), "axis_u": mr.axis_u.tolist(),
                 "u_min_m": mr.u_min, "u_max_m": mr.u_max, "half_height_m": mr.half_height, "ob_m": mr.ob, "thickness_m": mr.thickness}
                for mr in self.mirrors
            ],
        }

    def save(self, path):
        """Write the configuration as a JSON document (schema psvs_sim.psvs_config, version 2)."""
        return write_json_document(path, SCHEMA, SCHEMA_VERSION, UNITS, {"config": self.to_dict(), "derived": self.derived()})

    @classmethod
    def load(cls, path) -> "PSVSConfig":
        """Read a file written by :meth:`save`; a corrupt, foreign, other-version or
        physically invalid file is a FileFormatError naming the path and the problem."""
        doc = read_json_document(path, SCHEMA, READABLE_VERSIONS)
        for key, unit in UNITS.items():  # the values are read in these units: a file saying otherwise contradicts itself
            if doc["units"].get(key) != unit:
                raise FileFormatError(f"{path}: field 'units.{key}' must be {unit!r}, got {doc['units'].get(key)!r}")
        record = require(doc, "config", str(path))
        if doc["schema_version"] == 1 and isinstance(record, dict):
            record = {**TOLERANCES, **record}  # a v1 file is a PSVS as drawn
        return cls.from_record(record, str(path))

    @classmethod
    def from_record(cls, record, where: str) -> "PSVSConfig":
        """:meth:`from_dict` for a mapping read from a file: any invalid content (unknown
        field, wrong type, physically impossible value) is a FileFormatError naming ``where``."""
        try:
            return cls.from_dict(record)
        except (PsvsSimError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{where}: invalid PSVS configuration: {exc}") from None

    def __eq__(self, other) -> bool:
        return isinstance(other, PSVSConfig) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(sorted((k, repr(v)) for k, v in self.to_dict().items())))
