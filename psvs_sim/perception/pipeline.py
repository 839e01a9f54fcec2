"""Perception end to end: complex image -> LED blobs -> pairs -> 3-D LEDs -> TOB pose.

* :class:`LedTracker` keeps a region of interest around the last found LEDs (tracking)
  and falls back to a full-frame search when the target is not found in it.
* :func:`estimate_from_pixels` is the same pipeline from blob centroids onward: the fast
  (render-free) path of the simulator feeds the exactly projected LED pixels plus noise
  here, and a user with another detector can too.

No MuJoCo here: give it a :class:`psvs_sim.optics.PSVSConfig` (the paper's equations) or
a calibration of a built PSVS (:class:`psvs_sim.perception.two_view.CalibratedPSVS`) and
an image from a real PSVS and it works the same; every result records the model.
"""

from __future__ import annotations

import time

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.jit import njit
from psvs_sim.perception import pose, stereo
from psvs_sim.perception.correspondence import Match, MatchSettings, match
from psvs_sim.perception.detection import Blob, DetectorSettings, detect_blobs
from psvs_sim.perception.result import PerceptionResult
from psvs_sim.perception.two_view import model_name
from psvs_sim.targets import LedTarget


def _as_blobs(points, sigma_px) -> tuple[list[Blob], np.ndarray, np.ndarray]:
    """Blobs from bare centroids: (N, 2) unordered, or (2, 3, 2) [view, LED]; NaN rows
    dropped; no pixels behind them (area 0, an empty bbox (0, 0, 0, 0), flux, peak and
    background NaN). Also returns their centroids (M, 2) and sigmas (M,) as arrays."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"pixels must be numeric (N, 2) or (2, 3, 2), got {type(points).__name__}") from None
    if p.ndim == 3 and p.shape[0] == 2 and p.shape[2] == 2:
        p = p.reshape(-1, 2)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InvalidInputError(f"pixels must have shape (N, 2) or (2, 3, 2), got {p.shape}")
    try:
        # broadcast into an owned C-contiguous array, whatever the input (the blobs own their
        # sigmas); a tenth of np.broadcast_to's cost
        sig = np.empty(len(p))
        sig[...] = np.asarray(sigma_px, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"sigma_px must be a positive number or one per point, got {sigma_px!r}") from None
    if not _positive_finite(sig):
        raise InvalidInputError("sigma_px must be positive and finite")
    if np.isfinite(p).all():
        c = p.copy()  # the blobs own their centroids
    else:
        if np.isinf(p).any():
            raise InvalidInputError("pixels have an infinite entry (use NaN for an unseen LED)")
        rows = np.isfinite(p).all(axis=1)
        c, sig = p[rows], sig[rows]
    nan = np.nan
    blobs = [
        Blob(centroid=ck, area_px=0, flux=nan, peak=nan, saturated_fraction=0.0, sigma_px=s,
             background=nan, elongation=1.0, bbox=(0, 0, 0, 0))
        for ck, s in zip(c, sig.tolist())
    ]
    return blobs, c, sig


@njit
def _positive_finite(x) -> bool:
    """Every entry of ``x`` (float64 (N,)) in (0, inf); NaN is not."""
    for v in x:
        if not (v > 0 and v < np.inf):
            return False
    return True


def _result(m: Match, blobs: list[Blob], c: np.ndarray, timing: dict) -> PerceptionResult:
    """The result of a match of the blobs ``blobs`` (centroids ``c`` (N, 2))."""
    view: list[str | None] = [None] * len(blobs)
    led: list[int | None] = [None] * len(blobs)
    if m.status == "found":  # match labels the LEDs exactly when it finds the target
        uv = c.take(m.left + m.right, 0).reshape(2, 3, 2)
        for k, (a, b) in enumerate(zip(m.left, m.right)):
            view[a], led[a], view[b], led[b] = "left", k, "right", k
        sides = pose.side_lengths(m.points)
    else:
        uv, sides = np.full((2, 3, 2), np.nan), None
    for a, b, _ in m.unlabelled:
        view[a], view[b] = "left", "right"
    return PerceptionResult(
        status=m.status,
        reason=m.reason,
        blobs=blobs,
        blob_view=view,
        blob_led=led,
        uv_left=uv[0],
        uv_right=uv[1],
        points_cam=m.points,
        unlabelled_pairs=[(blobs[a].centroid, blobs[b].centroid, p) for a, b, p in m.unlabelled],
        T_cam_tob=m.T_cam_tob,
        covariance=m.covariance,
        side_lengths_m=sides,
        fit_chi2=m.fit_chi2,
        disparity_mode_px=m.disparity_mode_px,
        n_hypotheses=m.n_hypotheses,
        timing_ms=timing,
    )


def _from_blobs(config, blobs: list[Blob], target, settings: MatchSettings, timing: dict) -> PerceptionResult:
    """The pipeline from detected blobs (flux and area known: the merged-blob test applies)."""
    c = np.array([b.centroid for b in blobs]).reshape(-1, 2)
    sig = np.array([b.sigma_px for b in blobs])
    flux = np.array([b.flux for b in blobs])
    area = np.array([b.area_px for b in blobs], dtype=float)
    detected = len(blobs) > 0 and np.isfinite(flux).all() and (area > 0).all()
    return _from_arrays(config, blobs, c, sig, target, settings, timing, flux if detected else None, area if detected else None)


def _from_arrays(config, blobs, c, sig, target, settings, timing, flux=None, area=None) -> PerceptionResult:
    t0 = time.perf_counter()
    m = match(config, c, sig, target, settings, flux, area)
    timing["match_pose_ms"] = (time.perf_counter() - t0) * 1e3
    res = _result(m, blobs, c, timing)
    res.model = model_name(config)
    return res


def estimate_from_pixels(
    config,
    pixels,
    sigma_px: float = 0.1,
    target: LedTarget = LedTarget(),
    settings: MatchSettings = MatchSettings(),
) -> PerceptionResult:
    """Perception from LED pixel centroids onward (no image): pairing, reconstruction, pose.

    ``pixels``: (N, 2) centroids in any order (the six blobs of a complex image, plus any
    spurious ones), or (2, 3, 2) [view (left, right), LED] as returned by a projection;
    the order is NOT used (the pairing is found as from an image). NaN rows are unseen
    LEDs. ``sigma_px``: centroid noise in pixels (scalar or per point; default 0.1), which
    sets the tolerances and the reported covariance.
    """
    stereo.check_config(config)
    t0 = time.perf_counter()
    blobs, c, sig = _as_blobs(pixels, sigma_px)
    res = _from_arrays(config, blobs, c, sig, target, settings, {})
    res.timing_ms["total_ms"] = (time.perf_counter() - t0) * 1e3
    return res


def _with_range_hint(reason: str | None, image: np.ndarray) -> str | None:
    """``reason`` plus the image's range when a uint16 image never leaves the 8-bit range:
    an 8-bit image stored in a 16-bit file (a PNG saved as 16 bits) is nearly black at the
    16-bit full scale, so its LEDs are below the detection threshold."""
    if image.dtype != np.uint16:
        return reason
    top = int(image.max())
    if top > 255:
        return reason
    hint = (f"the uint16 image only reaches {top} of 65535: an 8-bit image stored as 16 bits? "
            "(convert it to uint8, or scale it to the 16-bit range)")
    return hint if not reason else f"{reason}; {hint}"


class LedTracker:
    """Stateful perception of the TOB in a stream of complex images.

    ``process(image)`` searches a region of interest around the last found LEDs (grown
    by ``roi_margin_px``, 24 px by default, and by half the size of one view's triangle, so a
    target moving fast between frames stays inside) and the full frame when the ROI does not
    give ``found``.
    """

    def __init__(
        self,
        config,
        target: LedTarget = LedTarget(),
        detector: DetectorSettings = DetectorSettings(),
        matcher: MatchSettings = MatchSettings(),
        roi_margin_px: float = 24.0,
    ):
        stereo.check_config(config)
        self.config, self.target, self.detector, self.matcher = config, target, detector, matcher
        self.roi_margin_px = float(roi_margin_px)
        self.roi: tuple[int, int, int, int] | None = None
        self.last: PerceptionResult | None = None

    def reset(self) -> None:
        self.roi, self.last = None, None

    def _check_image(self, image) -> None:
        if not isinstance(image, np.ndarray):
            raise InvalidInputError(f"image must be a NumPy array, got {type(image).__name__}")
        want = (self.config.height_px, self.config.width_px)
        if image.shape[:2] != want:
            size = f"{image.shape[1]} x {image.shape[0]} pixels" if image.ndim > 1 else f"of shape {image.shape}"
            raise InvalidInputError(f"image is {size}, the configuration expects {want[1]} x {want[0]}")

    def _once(self, image, roi) -> PerceptionResult:
        t0 = time.perf_counter()
        det = detect_blobs(image, self.detector, roi)
        timing = {"detect_ms": (time.perf_counter() - t0) * 1e3}
        if det.saturated_image:
            return PerceptionResult("lost", reason="image saturated", timing_ms=timing, model=model_name(self.config))
        return _from_blobs(self.config, det.blobs, self.target, self.matcher, timing)

    def process(self, image: np.ndarray) -> PerceptionResult:
        """Perceive the TOB in one complex image (uint8/uint16/float, (H, W) or RGB)."""
        self._check_image(image)
        t0 = time.perf_counter()
        res = None if self.roi is None else self._once(image, self.roi)
        if res is None or not res.found:
            res = self._once(image, None)
            if not res.found:
                res.reason = _with_range_hint(res.reason, image)
        res.timing_ms["total_ms"] = (time.perf_counter() - t0) * 1e3
        self.roi = self._next_roi(res)
        self.last = res
        return res

    def process_blobs(self, blobs_or_centroids, sigma_px: float = 0.1) -> PerceptionResult:
        """The pipeline from already-detected :class:`Blob` objects or (N, 2) centroids onward."""
        t0 = time.perf_counter()
        if isinstance(blobs_or_centroids, (list, tuple)) and blobs_or_centroids and all(isinstance(b, Blob) for b in blobs_or_centroids):
            blobs = list(blobs_or_centroids)
        else:
            blobs = _as_blobs(blobs_or_centroids, sigma_px)[0]
        res = _from_blobs(self.config, blobs, self.target, self.matcher, {})
        res.timing_ms["total_ms"] = (time.perf_counter() - t0) * 1e3
        self.last = res
        return res

    def _next_roi(self, res: PerceptionResult):
        if not res.found:
            return None
        uv = np.vstack([res.uv_left, res.uv_right])
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        size = np.maximum(np.ptp(res.uv_left, axis=0), np.ptp(res.uv_right, axis=0))
        grow = self.roi_margin_px + 0.5 * size
        x0, y0 = np.floor(lo - grow).astype(int)
        x1, y1 = np.ceil(hi + grow).astype(int)
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, self.config.width_px), min(y1, self.config.height_px)
        return (int(x0), int(y0), int(x1), int(y1))
