"""The operator: a human hand moving the TOB, pin down, along a :class:`~psvs_sim.teach.shapes.GuidePath`.

The TOB pose is an exact, deterministic function of time (``pose(t)``), drawn once from a
seeded ``numpy.random.Generator``:

* **Speed**: the path is split at its corners; each segment is a minimum-jerk stroke
  ``s = L (10 f^3 - 15 f^4 + 6 f^5)`` (the human reaching profile, Flash & Hogan 1985)
  whose mean speed is drawn around ``speed_mps``, and whose phase ``f`` is itself warped
  by a random smooth monotone function (the hand is not perfectly regular). Between
  segments the hand pauses at the corner for a random time; it also holds still at the
  start (so the servo settles) and at the end.
* **Tremor**: band-limited noise on the pin tip position, a sum of sinusoids with random
  frequencies in ``tremor_band_hz`` (physiological tremor, 8-12 Hz) and random phases,
  scaled to ``tremor_rms_m`` per axis.
* **Wobble**: a slow random rotation of the TOB about the pin tip (the operator's wrist),
  sinusoids in ``wobble_band_hz`` scaled to ``wobble_rms_rad`` per axis. Pivoting about the
  tip keeps the pin on the edge while the TOB tilts.

The defaults (15 mm/s, 0.1 mm tremor, 0.3 deg wobble) describe a careful operator tracing
a seam to be welded; at 40 mm/s the minimum-jerk strokes along the trapezium's 62 mm legs
need more joint jerk than the PUMA's limits allow in replay.

The pin is fixed under the TOB along its +z axis (the TOB's +z points away from the lit
face, i.e. toward the piece): ``T_tob_pin = translation(0, 0, pin_length_m)``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from psvs_sim.errors import ConfigError
from psvs_sim.geometry import invert_pose, make_pose
from psvs_sim.teach.shapes import GuidePath
from psvs_sim.validation import finite_array, pose_matrix


@dataclass(frozen=True)
class OperatorParams:
    """Parameters of the operator model (SI units)."""

    speed_mps: float = 0.015  # mean pin speed along a segment (a careful operator teaching a seam)
    speed_spread: float = 0.15  # relative standard deviation of a segment's mean speed
    speed_warp: float = 0.15  # amplitude of the within-segment speed variation (0 = pure minimum jerk)
    corner_pause_s: float = 0.6  # mean pause at a corner
    pause_spread: float = 0.3  # relative standard deviation of a pause
    start_hold_s: float = 1.0
    end_hold_s: float = 1.0
    tremor_rms_m: float = 0.0001
    tremor_band_hz: tuple[float, float] = (8.0, 12.0)
    wobble_rms_rad: float = float(np.radians(0.3))
    wobble_band_hz: tuple[float, float] = (0.05, 0.3)
    pin_length_m: float = 0.060
    n_sines: int = 24  # sinusoids per axis in the tremor and wobble noise

    def __post_init__(self):
        for name in ("speed_mps", "pin_length_m"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) <= 0:
                raise ConfigError(f"OperatorParams.{name} must be positive, got {getattr(self, name)}")
        for name in ("speed_spread", "speed_warp", "corner_pause_s", "pause_spread", "start_hold_s", "end_hold_s", "tremor_rms_m", "wobble_rms_rad"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise ConfigError(f"OperatorParams.{name} must be >= 0, got {getattr(self, name)}")
        if self.speed_warp >= 0.5:
            raise ConfigError(f"OperatorParams.speed_warp must be below 0.5 (the hand never stops mid-segment), got {self.speed_warp}")
        for name in ("tremor_band_hz", "wobble_band_hz"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ConfigError(f"OperatorParams.{name} must be (low, high) with 0 < low <= high, got {(lo, hi)}")
        if self.n_sines < 1:
            raise ConfigError(f"OperatorParams.n_sines must be >= 1, got {self.n_sines}")

    def to_dict(self) -> dict:
        return asdict(self)


class _SumOfSines:
    """Band-limited noise on D axes: sum of n sinusoids per axis, RMS ``rms`` per axis."""

    def __init__(self, rng: np.random.Generator, band_hz, rms: float, n: int, dims: int = 3):
        self.freq = rng.uniform(band_hz[0], band_hz[1], size=(dims, n))
        self.phase = rng.uniform(0.0, 2.0 * np.pi, size=(dims, n))
        self.amp = rms * np.sqrt(2.0 / n)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """(N, D) values at times ``t``."""
        arg = 2.0 * np.pi * self.freq[None] * t[:, None, None] + self.phase[None]
        return self.amp * np.sin(arg).sum(axis=2)


def _min_jerk(f: np.ndarray) -> np.ndarray:
    return f**3 * (10.0 - 15.0 * f + 6.0 * f**2)


class Operator:
    """The TOB's true pose over time while a simulated hand drives its pin along ``path``.

    ``R_base_tob`` is the hand's nominal TOB orientation (held while moving; the wobble is
    added on top). ``rng`` is a seed or a ``numpy.random.Generator``.
    """

    def __init__(self, path: GuidePath, R_base_tob, params: OperatorParams | None = None, rng=0):
        self.path = path
        self.params = params or OperatorParams()
        self.R_nominal = pose_matrix(make_pose(np.asarray(R_base_tob, dtype=float)), "R_base_tob")[:3, :3]
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        p = self.params
        bounds = np.concatenate([[0.0], path.corners, [path.length]])
        self._seg_s0 = bounds[:-1]
        self._seg_len = np.diff(bounds)
        n = len(self._seg_len)
        speed = p.speed_mps * np.clip(1.0 + p.speed_spread * rng.standard_normal(n), 0.3, None)
        self._seg_T = self._seg_len / speed
        pauses = p.corner_pause_s * np.clip(1.0 + p.pause_spread * rng.standard_normal(max(n - 1, 0)), 0.0, None)
        gaps = np.concatenate([[p.start_hold_s], pauses])
        self._seg_t0 = np.cumsum(gaps) + np.concatenate([[0.0], np.cumsum(self._seg_T)[:-1]])
        self.duration = float(self._seg_t0[-1] + self._seg_T[-1] + p.end_hold_s)
        # Warp f -> f + sum_k c_k sin(pi k f) / (pi k): fixed ends, derivative 1 + sum c_k cos(pi k f),
        # which stays >= 1 - 2 * speed_warp > 0 because sum |c_k| <= 2 * speed_warp.
        c = rng.uniform(-1.0, 1.0, size=(n, 3))
        self._warp = 2.0 * p.speed_warp * c / np.maximum(np.abs(c).sum(axis=1, keepdims=True), 1e-12)
        self._tremor = _SumOfSines(rng, p.tremor_band_hz, p.tremor_rms_m, p.n_sines)
        self._wobble = _SumOfSines(rng, p.wobble_band_hz, p.wobble_rms_rad, p.n_sines)
        self.T_tob_pin = make_pose(t=[0.0, 0.0, p.pin_length_m])

    def arc_length(self, t) -> np.ndarray:
        """Nominal arc length of the pin tip along the path at times ``t`` (no tremor)."""
        t = np.atleast_1d(finite_array(t, "t", None)).astype(float)
        idx = np.clip(np.searchsorted(self._seg_t0, t, side="right") - 1, 0, len(self._seg_T) - 1)
        f = np.clip((t - self._seg_t0[idx]) / self._seg_T[idx], 0.0, 1.0)
        k = np.arange(1, 4)
        f = f + (self._warp[idx] * np.sin(np.pi * k[None] * f[:, None]) / (np.pi * k[None])).sum(axis=1)
        return self._seg_s0[idx] + self._seg_len[idx] * _min_jerk(np.clip(f, 0.0, 1.0))

    def pin_poses(self, t) -> np.ndarray:
        """(N, 4, 4) true pin-tip poses in the robot base frame at times ``t`` (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))

        out = np.tile(np.eye(4), (len(t), 1, 1))
        out[:, :3, :3] = self.R_nominal @ Rotation.from_rotvec(self._wobble(t)).as_matrix()
        out[:, :3, 3] = self.path.points(self.arc_length(t)) + self._tremor(t)
        return out

    def poses(self, t) -> np.ndarray:
        """(N, 4, 4) true TOB poses ``T_base_tob`` at times ``t`` (s)."""
        return self.pin_poses(t) @ invert_pose(self.T_tob_pin)

    def pose(self, t: float) -> np.ndarray:
        """The true TOB pose ``T_base_tob`` (4x4, metres) at time ``t`` (s)."""
        return self.poses([t])[0]

    def corner_times(self) -> np.ndarray:
        """Start times of the pauses at the path's corners (s)."""
        return self._seg_t0[:-1] + self._seg_T[:-1]
