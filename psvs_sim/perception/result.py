"""What perception saw in one complex image: :class:`PerceptionResult`.

``status`` is one of

* ``found``: the three LEDs seen in both views, paired, identified, and consistent with
  the target's triangle; ``T_cam_tob`` and its covariance are set.
* ``partial``: some LEDs paired between the views, not all three (an LED hidden, out of
  the field of view in one view); the pairs and their 3-D points are reported, no pose.
* ``ambiguous``: enough blobs, but no single consistent interpretation (merged blobs,
  overlapping views, an apex that cannot be told from the base, two different
  triangles that both fit); no pose. Never a wrong pose silently.
* ``lost``: nothing that can be paired (no LEDs, blank or saturated image).

Arrays are SI (pixels, metres); unknown entries are NaN in the arrays and ``null`` in
:meth:`PerceptionResult.to_json_dict`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from psvs_sim.geometry import pose_to_state
from psvs_sim.perception.detection import Blob

STATUSES = ("found", "partial", "lost", "ambiguous")


def _nan(shape) -> np.ndarray:
    return np.full(shape, np.nan)


@dataclass
class PerceptionResult:
    status: str
    reason: str = ""
    blobs: list[Blob] = field(default_factory=list)
    #: per blob: "left", "right" or None (not used), and the LED it is (0, 1, 2) or None
    blob_view: list[str | None] = field(default_factory=list)
    blob_led: list[int | None] = field(default_factory=list)
    uv_left: np.ndarray = field(default_factory=lambda: _nan((3, 2)))  # rows in LED order
    uv_right: np.ndarray = field(default_factory=lambda: _nan((3, 2)))
    points_cam: np.ndarray = field(default_factory=lambda: _nan((3, 3)))  # metres, camera frame
    #: pairs found without a known LED identity (status "partial", or "ambiguous" with an
    #: undecidable apex): [(uv_left, uv_right, point)]
    unlabelled_pairs: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    T_cam_tob: np.ndarray | None = None
    covariance: np.ndarray | None = None  # 6x6 (t [m], rotation vector [rad]) in the camera frame
    side_lengths_m: np.ndarray | None = None  # opposite LED 0, 1, 2
    fit_chi2: float | None = None  # weighted rigid fit of the target (3 dof)
    disparity_mode_px: float | None = None  # the most probable candidate distance (Section V)
    n_hypotheses: int = 0  # consistent pairings considered
    #: the model of the PSVS the result comes from (perception.two_view.PAPER_MODEL or GENERAL_MODEL)
    model: str = "paper_eqs_12_19"
    timing_ms: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.status == "found" and self.T_cam_tob is None:
            raise ValueError("a 'found' result needs T_cam_tob")
        if self.status != "found" and self.T_cam_tob is not None:
            raise ValueError("only a 'found' result carries a pose")

    @property
    def found(self) -> bool:
        return self.status == "found"

    @property
    def leds_seen(self) -> list[bool]:
        """Per LED (apex, +y, -y): paired in both views and identified."""
        return [bool(np.all(np.isfinite(self.uv_left[k])) and np.all(np.isfinite(self.uv_right[k]))) for k in range(3)]

    @property
    def disparity_px(self) -> np.ndarray:
        """(3,) u_left - u_right per LED (NaN when unknown)."""
        return self.uv_left[:, 0] - self.uv_right[:, 0]

    @property
    def pose_sigma(self) -> np.ndarray | None:
        """1-sigma (tx, ty, tz [m], rx, ry, rz [rad]) from the covariance."""
        return None if self.covariance is None else np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def to_json_dict(self) -> dict:
        """A JSON-ready summary in SI (metres, pixels) plus ``pose_mm_deg`` (the paper's state vector)."""

        def opt(a):
            a = np.asarray(a, dtype=float)
            return [None if not np.isfinite(x) else float(x) for x in a] if a.ndim == 1 else [opt(r) for r in a]

        blobs = []
        for b, view, led in zip(self.blobs, self.blob_view, self.blob_led):
            blobs.append({**b.to_json_dict(), "view": view, "led": led})
        out = {
            "status": self.status,
            "reason": self.reason,
            "model": self.model,
            "leds_seen": self.leds_seen,
            "blobs": blobs,
            "uv_left_px": opt(self.uv_left),
            "uv_right_px": opt(self.uv_right),
            "disparity_px": opt(self.disparity_px),
            "points_cam_m": opt(self.points_cam),
            "unlabelled_pairs": [
                {"uv_left_px": opt(a), "uv_right_px": opt(b), "point_cam_m": opt(p)} for a, b, p in self.unlabelled_pairs
            ],
            "T_cam_tob": None if self.T_cam_tob is None else self.T_cam_tob.tolist(),
            "pose_mm_deg": None if self.T_cam_tob is None else pose_to_state(self.T_cam_tob).tolist(),
            "pose_sigma_mm_deg": None,
            "side_lengths_mm": None if self.side_lengths_m is None else opt(np.asarray(self.side_lengths_m) * 1000),
            "fit_chi2": self.fit_chi2,
            "disparity_mode_px": self.disparity_mode_px,
            "n_hypotheses": self.n_hypotheses,
            "timing_ms": dict(self.timing_ms),
        }
        sig = self.pose_sigma
        if sig is not None:
            out["pose_sigma_mm_deg"] = (np.concatenate([sig[:3] * 1000, np.degrees(sig[3:])])).tolist()
        return out
