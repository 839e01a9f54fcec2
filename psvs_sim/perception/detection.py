"""Bright-blob (LED) detection in a complex image, with sub-pixel centroids.

The LEDs of the TOB are small bright spots on a dark plate; in the complex image each
LED appears twice (once per view), each copy carrying about half of its light
(``IC = k IL + (1 - k) IR``, k = 0.5). The detector:

1. takes one brightness channel (the red one by default: the paper's LEDs are red),
2. estimates the background level and the noise from a sparse sample of the search
   region (median, and the rms of neighbour differences within 5 MAD: robust to the
   spots themselves and to smooth ambient light); each blob's centroid subtracts its own local
   background (mean of the free pixels around it),
3. thresholds at ``background + max(k_sigma * noise, min_contrast * full_scale)`` and
   labels connected components with OpenCV,
4. rejects components that cannot be LEDs: too small or too large, not compact
   (a ring, a streak, an irregular reflection), or with a saturated core away from the
   centre (a specular glint on an edge),
5. measures each survivor's intensity-weighted centroid (background subtracted, over the
   component dilated by ``wing_px`` pixels so the faint wings count) and its first-order
   centroid noise ``var(u) = sigma^2 sum (u_i - u_c)^2 / (sum w_i)^2``, plus, for a
   flat-topped blob (saturated, or a hard-edged rendered disc), the jitter of its
   pixelated edge ``plateau_fraction / (12 pi r)``.

Speed (it runs on every frame): the mask is grouped into 8x8-pixel cells read as 8-byte
words, only the groups' boxes are labelled at full resolution, and all blobs of a frame
are measured together, their patches stacked into one zero-padded array whose image
moments come from one matrix product.

Pure NumPy + OpenCV: no MuJoCo, so it runs on complex images from a real PSVS.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np

from psvs_sim.errors import InvalidInputError

_CHANNELS = {"red": 0, "green": 1, "blue": 2}


@dataclass(frozen=True)
class DetectorSettings:
    """Tuning of :func:`detect_blobs`. Areas in pixels, contrasts as fractions of full scale."""

    channel: str = "red"  # "red" | "green" | "blue" | "max" | "mean" for colour images (RGB order)
    k_sigma: float = 6.0  # threshold above background in noise standard deviations ...
    min_contrast: float = 0.12  # ... and at least this fraction of full scale
    min_area_px: int = 2
    max_area_px: int = 2500
    max_elongation: float = 3.5  # sqrt of the ratio of the principal second moments
    min_fill: float = 0.55  # area / area of the moment ellipse (1 for a disc or an ellipse)
    saturation_level: float = 0.98  # fraction of full scale counted as saturated
    max_saturated_offset: float = 0.5  # saturated-core offset from the centroid / equivalent radius
    max_blobs: int = 16  # keep the brightest ones beyond this (correspondence is combinatorial)
    sample_step_px: int = 9  # background/noise from every n-th pixel in each direction
    wing_px: int = 2  # the centroid also weighs pixels this far outside the thresholded blob

    def __post_init__(self):
        if self.channel not in (*_CHANNELS, "max", "mean"):
            raise InvalidInputError(f"DetectorSettings.channel must be one of red, green, blue, max, mean; got {self.channel!r}")
        for name in ("k_sigma", "min_contrast", "max_elongation", "min_fill", "saturation_level", "max_saturated_offset"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InvalidInputError(f"DetectorSettings.{name} must be positive and finite, got {v}")
        if not 1 <= self.min_area_px <= self.max_area_px:
            raise InvalidInputError(f"DetectorSettings needs 1 <= min_area_px <= max_area_px, got {self.min_area_px}, {self.max_area_px}")
        if self.max_blobs < 1 or self.sample_step_px < 1 or not 0 <= self.wing_px <= 8:
            raise InvalidInputError("DetectorSettings.max_blobs and sample_step_px must be >= 1, wing_px in [0, 8]")


@dataclass(frozen=True)
class Blob:
    """One bright spot. Pixel coordinates (u right, v down, pixel centres at integers)."""

    centroid: np.ndarray  # (2,) intensity-weighted (u, v)
    area_px: int
    flux: float  # background-subtracted intensity sum, in full-scale units (1.0 = one saturated pixel)
    peak: float  # brightest pixel, fraction of full scale
    saturated_fraction: float
    sigma_px: float  # 1-sigma centroid noise per axis (first order, from the image noise)
    background: float  # local background level around the blob, fraction of full scale
    elongation: float
    bbox: tuple[int, int, int, int]  # x, y, w, h

    def to_json_dict(self) -> dict:
        """JSON-ready fields; quantities a bare centroid does not have (flux, ...) are null."""

        def num(x):
            return float(x) if np.isfinite(x) else None

        return {
            "u_px": float(self.centroid[0]),
            "v_px": float(self.centroid[1]),
            "area_px": int(self.area_px),
            "flux": num(self.flux),
            "peak": num(self.peak),
            "background": num(self.background),
            "saturated_fraction": float(self.saturated_fraction),
            "sigma_px": float(self.sigma_px),
            "elongation": float(self.elongation),
        }


@dataclass(frozen=True)
class Detection:
    """What :func:`detect_blobs` saw: the accepted blobs and the image statistics."""

    blobs: list[Blob]
    background: float  # fraction of full scale
    noise_sigma: float  # fraction of full scale
    threshold: float  # fraction of full scale
    n_components: int  # above threshold, before rejection
    n_rejected: int
    saturated_image: bool = False
    roi: tuple[int, int, int, int] | None = None  # x0, y0, x1, y1 searched (None: full frame)
    notes: list[str] = field(default_factory=list)


def brightness(image: np.ndarray, channel: str = "red") -> tuple[np.ndarray, float]:
    """The single channel searched for LEDs and its full-scale value.

    Accepts uint8 or uint16 (full scale 255 / 65535) and float images in [0, 1], either
    (H, W) or RGB (H, W, 3) / RGBA (H, W, 4). Anything else is an :class:`InvalidInputError`.
    """
    if not isinstance(image, np.ndarray):
        raise InvalidInputError(f"image must be a NumPy array, got {type(image).__name__}")
    if image.ndim == 3 and image.shape[2] in (3, 4):
        if channel in _CHANNELS:
            gray = image[:, :, _CHANNELS[channel]]
        elif channel == "max":
            gray = image[:, :, :3].max(axis=2)
        else:
            gray = image[:, :, :3].mean(axis=2, dtype=np.float32)
    elif image.ndim == 2:
        gray = image
    else:
        raise InvalidInputError(f"image must have shape (H, W), (H, W, 3) or (H, W, 4), got {image.shape}")
    if gray.shape[0] < 8 or gray.shape[1] < 8:
        raise InvalidInputError(f"image is too small to search for LEDs: {gray.shape[1]} x {gray.shape[0]} pixels")
    if gray.dtype == np.uint8:
        full = 255.0
    elif gray.dtype == np.uint16:
        full = 65535.0
    elif gray.dtype in (np.float32, np.float64):
        if not np.all(np.isfinite(gray)):
            raise InvalidInputError("image has non-finite pixels (NaN or inf)")
        full = 1.0
    else:
        raise InvalidInputError(f"image dtype must be uint8, uint16, float32 or float64, got {gray.dtype}")
    return np.ascontiguousarray(gray), full


def _check_roi(roi, shape) -> tuple[int, int, int, int]:
    h, w = shape
    x0, y0, x1, y1 = (int(round(float(c))) for c in roi)
    x0, y0 = max(0, x0), max(0, y0)
    x1, y1 = min(w, x1), min(h, y1)
    if x1 - x0 < 4 or y1 - y0 < 4:
        raise InvalidInputError(f"region of interest {tuple(roi)} does not overlap the {w} x {h} image")
    return x0, y0, x1, y1


def detect_blobs(image: np.ndarray, settings: DetectorSettings = DetectorSettings(), roi=None) -> Detection:
    """Find LED-like bright blobs in ``image`` (see the module docstring).

    ``roi`` = (x0, y0, x1, y1) restricts the search (tracking); centroids are always in
    full-image pixels. Never raises from inside OpenCV: bad images raise
    :class:`InvalidInputError` here, a saturated or blank image returns no blobs.
    """
    gray, full = brightness(image, settings.channel)
    x0 = y0 = 0
    if roi is not None:
        x0, y0, x1, y1 = _check_roi(roi, gray.shape)
        gray = gray[y0:y1, x0:x1]
    # A step so long that the sample (from s // 2) would be empty, in a small region of
    # interest (4 x 4 pixels up) or image, is cut to the longest that leaves one pixel and
    # its right neighbour: s // 2 <= h - 1 and s // 2 <= w - 2.
    s = min(settings.sample_step_px, 2 * gray.shape[0] - 1, 2 * gray.shape[1] - 3)
    sample = gray[s // 2 :: s, s // 2 : -1 : s].astype(np.float32)
    background = lower_median(sample)
    # Noise from differences of horizontal neighbours: blind to smooth ambient gradients.
    diff = sample - gray[s // 2 :: s, s // 2 + 1 :: s][:, : sample.shape[1]]
    # The MAD of integer pixels is itself an integer (too coarse): take the rms of the
    # differences within 5 MAD (the LEDs and edges are out), which is continuous.
    adiff = np.abs(diff)
    mad = lower_median(adiff)
    inliers = diff[adiff <= 5.0 * max(mad, 1.0 if gray.dtype.kind == "u" else 1e-6 * full)].astype(np.float64)
    rms = math.sqrt((inliers * inliers).sum() / inliers.size) if inliers.size else 0.0
    # Half a quantisation step keeps a noise-free 8-bit image from getting a zero threshold.
    noise = max(rms / math.sqrt(2.0), 0.5 if gray.dtype.kind == "u" else 1e-4 * full)
    sat_level = settings.saturation_level * full
    roi_out = None if roi is None else (x0, y0, x0 + gray.shape[1], y0 + gray.shape[0])
    if background >= sat_level:
        return Detection([], background / full, noise / full, 1.0, 0, 0, True, roi_out, ["image saturated"])
    thr = background + max(settings.k_sigma * noise, settings.min_contrast * full)
    if thr >= full:
        return Detection([], background / full, noise / full, thr / full, 0, 0, False, roi_out, ["background too bright"])
    components = _components(gray, thr, settings.wing_px)
    # Too small or too large is told by the pixel count alone: only the others are measured.
    sized = [c for c in components if settings.min_area_px <= c.area <= settings.max_area_px]
    blobs = [b for b in _measure(gray, sized, (x0, y0), background, noise, thr, sat_level, full, settings) if b is not None]
    rejected = len(components) - len(blobs)
    notes: list[str] = []
    if len(blobs) > settings.max_blobs:
        notes.append(f"{len(blobs)} blobs, kept the {settings.max_blobs} brightest")
        blobs = sorted(blobs, key=lambda b: -b.flux)[: settings.max_blobs]
    return Detection(blobs, background / full, noise / full, thr / full, len(components), rejected, False, roi_out, notes)


_CELL = 8  # coarse cell (pixels) for grouping above-threshold pixels


class _Component(NamedTuple):
    """One 8-connected component above threshold, with a margin of ``wing`` pixels."""

    labels: np.ndarray  # component labels of the patch (0: below threshold)
    label: int  # this component's label in ``labels``
    area: int  # its pixel count
    x0: int  # patch origin in the searched image
    y0: int


def _components(gray: np.ndarray, thr: float, wing: int) -> list[_Component]:
    """The connected components above ``thr``, in a fixed order (groups of cells in scan
    order, then components in scan order within their group).

    Labelling a whole 640x480 frame costs about a millisecond, but LED pixels are few:
    group the above-threshold pixels into coarse cells, label the tiny cell grid, and
    label full-resolution pixels only inside each group's box. Each patch has a margin of
    ``wing`` pixels so the centroid can include the faint wings.
    """
    h, w = gray.shape
    # Occupied cells from the maximum of each cell (one pass over the image, no full-size
    # mask), thresholded into rows padded to whole cells so that 8 bytes are one cell.
    full_rows = h // _CELL * _CELL
    peak = np.empty((-(-h // _CELL), w), gray.dtype)
    gray[:full_rows].reshape(-1, _CELL, w).max(axis=1, out=peak[: h // _CELL])
    if full_rows < h:
        gray[full_rows:].max(axis=0, out=peak[-1])
    cell_mask = np.zeros((peak.shape[0], -(-w // _CELL) * _CELL), np.uint8)
    _above(peak, thr, cell_mask[:, :w])
    n, cell_labels, stats, _ = _label((cell_mask.view(np.uint64) != 0).view(np.uint8))
    if n == 1:
        return []
    # The groups' boxes (cells plus margin) thresholded side by side into one mosaic, at
    # least one zero column apart, and labelled in one call. Boxes start at even columns:
    # OpenCV numbers components in the scan order of 2x2 blocks, so each box keeps the
    # label order it has alone.
    boxes = []  # (mosaic column, x0, y0, width, height)
    mx = 0
    for cx, cy, cw, ch, _ in stats.tolist()[1:]:
        px0, py0 = max(cx * _CELL - wing, 0), max(cy * _CELL - wing, 0)
        px1, py1 = min((cx + cw) * _CELL + wing, w), min((cy + ch) * _CELL + wing, h)
        boxes.append((mx, px0, py0, px1 - px0, py1 - py0))
        mx += (px1 - px0 + 2) // 2 * 2
    mosaic = np.zeros((max(b[4] for b in boxes), mx), np.uint8)
    for mx, px0, py0, bw, bh in boxes:
        _above(gray[py0 : py0 + bh, px0 : px0 + bw], thr, mosaic[:bh, mx : mx + bw])
    _, labels, fstats, _ = _label(mosaic)
    starts = [b[0] for b in boxes]
    in_box: list[list[tuple]] = [[] for _ in boxes]
    for lab, st in enumerate(fstats.tolist()[1:], 1):
        in_box[bisect.bisect_right(starts, st[0]) - 1].append((lab, *st))
    out = []
    for group, ((mx, px0, py0, sw, sh), comps) in enumerate(zip(boxes, in_box), 1):
        for lab, bx, by, bw, bh, area in comps:
            # Boxes of neighbouring groups overlap: keep a component in its own group only
            # (a lone component in the box is this group's: the group's pixels are in it).
            if len(comps) > 1:
                fx = bx - mx + int(np.argmax(labels[by, bx : bx + bw] == lab))  # a pixel of the component's top row
                if cell_labels[(by + py0) // _CELL, (fx + px0) // _CELL] != group:
                    continue
            qx0, qy0 = max(bx - wing, mx), max(by - wing, 0)
            qx1, qy1 = min(bx + bw + wing, mx + sw), min(by + bh + wing, sh)
            out.append(_Component(labels[qy0:qy1, qx0:qx1], lab, area, px0 + qx0 - mx, py0 + qy0))
    return out


def _above(image: np.ndarray, thr: float, out: np.ndarray) -> None:
    """``out`` (uint8) = 255 where ``image > thr``, else 0: OpenCV's binary threshold."""
    if image.dtype == np.uint8:
        cv2.threshold(image, thr, 255, cv2.THRESH_BINARY, dst=out)
    else:  # OpenCV thresholds into the image's own type
        out[...] = cv2.threshold(image, thr, 255, cv2.THRESH_BINARY)[1]


def _label(binary: np.ndarray):
    """``cv2.connectedComponentsWithStats`` (8-connected) with 16-bit labels where they
    cannot overflow (8-connected components of an h x w image are at most
    ceil(h/2) ceil(w/2)): the same labels and statistics, several times faster than with
    32-bit labels."""
    h, w = binary.shape
    ltype = cv2.CV_16U if ((h + 1) // 2) * ((w + 1) // 2) <= 65535 else cv2.CV_32S
    return cv2.connectedComponentsWithStats(binary, None, None, None, 8, ltype)  # (positional: cheaper binding)


def _measure(gray, components, origin, background, noise, thr, sat_level, full, settings: DetectorSettings) -> list[Blob | None]:
    """:func:`_measure_batch` over patches of similar size (one padded stack each)."""
    batches: dict[tuple[int, int], list[int]] = {}
    for i, c in enumerate(components):
        h, w = c.labels.shape
        batches.setdefault((h // _CELL, w // _CELL), []).append(i)
    if len(batches) == 1:
        return _measure_batch(gray, components, origin, background, noise, thr, sat_level, full, settings)
    out: list[Blob | None] = [None] * len(components)
    for idx in batches.values():
        for i, blob in zip(idx, _measure_batch(gray, [components[i] for i in idx], origin, background, noise, thr, sat_level, full, settings)):
            out[i] = blob
    return out


def _measure_batch(gray, batch: list[_Component], origin, background, noise, thr, sat_level, full, settings: DetectorSettings) -> list[Blob | None]:
    """Centroid, flux, shape and noise of each component, or None if it cannot be an LED.

    The patches are stacked in one zero-padded array (n, h, w), so each step below is one
    NumPy/OpenCV call for the whole batch, and every sum is an image moment.
    """
    n = len(batch)
    h = max(c.labels.shape[0] for c in batch)
    w = max(c.labels.shape[1] for c in batch) + settings.wing_px  # room for the dilation right of each patch
    p = np.zeros((n, h, w), np.float32)
    labels = np.full((n, h, w), -1, np.int32)  # -1: padding, neither free nor the blob's own
    for k, c in enumerate(batch):
        ph, pw = c.labels.shape
        p[k, :ph, :pw] = gray[c.y0 : c.y0 + ph, c.x0 : c.x0 + pw]
        labels[k, :ph, :pw] = c.labels
    own = labels == np.array([c.label for c in batch], np.int32)[:, None, None]
    # Pixels of other components stay out of a blob's support.
    free = labels == 0
    free |= own
    # Dilate the patches side by side (OpenCV's morphology is cheaper on wide rows than on tall ones).
    wide = np.ascontiguousarray(own.transpose(1, 0, 2)).view(np.uint8).reshape(h, n * w)
    grown = cv2.dilate(wide, _disc(settings.wing_px)).view(bool).reshape(h, n, w).transpose(1, 0, 2)
    support = np.logical_and(grown, free)
    stage = np.empty((7, n, h, w))  # ring, intensity on the ring; own, support, weights, saturated, high
    # Local background from the patch's free pixels outside the support (ambient light varies).
    np.not_equal(free, support, out=stage[0])
    np.multiply(p, stage[0], out=stage[1])
    bg = [s * (1.0 / c) if c >= 8 else background for c, s in zip(*stage[:2].reshape(2, n, -1).sum(axis=2).tolist())]
    p_own = np.where(own, p, -np.inf)
    top = p_own.max(axis=(1, 2)).tolist()
    stage[2], stage[3] = own, support
    # background-subtracted weights on the support (in float32, as OpenCV subtracts), zero elsewhere
    weight = p - np.array(bg, np.float32)[:, None, None]
    np.maximum(weight, 0.0, out=weight)
    np.multiply(weight, support, out=stage[4])
    np.greater_equal(p_own, np.float32(sat_level), out=stage[5])
    # pixels above 80 % of the blob's height
    np.greater_equal(p_own, np.array([b + 0.8 * (t - b) for b, t in zip(bg, top)], np.float32)[:, None, None], out=stage[6])
    ox0, oy0 = origin
    return [
        _blob(c, c.x0 + ox0, c.y0 + oy0, mo, msup, mw, msat, mhigh, t, b, noise, thr, sat_level, full, settings)
        for c, (mo, msup, mw, msat, mhigh), t, b in zip(batch, _moments(stage[2:]).transpose(1, 0, 2).tolist(), top, bg)
    ]


def _blob(c: _Component, ox, oy, mo, msup, mw, msat, mhigh, top, background, noise, thr, sat_level, full, settings: DetectorSettings) -> Blob | None:
    """One component's blob from its sums (moments of its own pixels ``mo``, its support
    ``msup``, its weights ``mw``, its saturated pixels ``msat``; the count of its pixels
    above 80 % of its height ``mhigh``), or None if it cannot be an LED."""
    area = c.area
    flux = mw[0]
    if flux <= 0:
        return None
    uc, vc = mw[1] / flux, mw[2] / flux
    # Second moments of the blob's own pixels: elongation and fill of its moment ellipse.
    mu20, mu02, mu11 = _central(mo)
    cuu, cvv, cuv = mu20 / area, mu02 / area, mu11 / area
    tr, det = cuu + cvv, cuu * cvv - cuv * cuv
    disc = math.sqrt(max(tr * tr / 4 - det, 0.0))
    lmax, lmin = tr / 2 + disc, max(tr / 2 - disc, 1e-12)
    elong = math.sqrt(lmax / lmin)
    # Pixel quantisation makes the moments of tiny blobs meaningless: judge shape from 9 pixels up.
    if area >= 9:
        fill = area / (4 * math.pi * math.sqrt(lmin * lmax))
        if elong > settings.max_elongation or fill < settings.min_fill:
            return None
    r_eq = math.sqrt(area / math.pi)
    n_sat = msat[0] if top >= sat_level else 0.0
    if n_sat and area >= 9:
        off = math.hypot(msat[1] / n_sat - uc, msat[2] / n_sat - vc)
        if off > settings.max_saturated_offset * r_eq:
            return None
    # sum over the support of the squared distance to the centroid (for the noise term)
    n_sup = msup[0]
    sup20, sup02, _ = _central(msup)
    spread = sup20 + sup02 + n_sup * ((msup[1] / n_sup - uc) ** 2 + (msup[2] / n_sup - vc) ** 2)
    # A flat-topped (saturated or hard-edged rendered) disc: each of its ~2 pi r edge pixels
    # is in or out of the disc, an area error of +-1/2 pixel at lever arm r, so the
    # centroid jitters by sqrt(1/12 / (pi r)) px with the sub-pixel position.
    # Flatness: the share of the blob above 80 % of its height, against the share a
    # Gaussian spot cut at the same threshold has, ln(1/0.8) / ln(1/tau) (0 for a smooth
    # spot, 1 for a flat disc; robust to noise, unlike counting pixels at the peak).
    plateau = 0.0
    tau = (thr - background) / (top - background) if top > background else 1.0
    if 0.0 < tau < 0.75:
        frac = mhigh[0] / area
        gauss = math.log(1 / 0.8) / math.log(1 / tau)
        # Pixel counts of small blobs are coarse: only a clear plateau counts.
        plateau = min(max(((frac - gauss) / (1 - gauss) - 0.25) / 0.5, 0.0), 1.0)
    ph, pw = c.labels.shape
    return Blob(
        centroid=np.array([uc + ox, vc + oy]),
        area_px=area,
        flux=flux / full,
        peak=top / full,
        saturated_fraction=n_sat / area,
        sigma_px=math.sqrt((noise**2 * 0.5 * spread) / flux**2 + plateau * _EDGE_VAR / (math.pi * r_eq)),
        background=background / full,
        elongation=elong,
        bbox=(ox, oy, pw, ph),
    )


def _central(m: list[float]) -> tuple[float, float, float]:
    """Central second moments (mu20, mu02, mu11) from raw moments (m00, m10, m01, m20, m02,
    m11), formed as ``cv2.moments`` forms them (bit for bit for pixel counts)."""
    inv = 1.0 / m[0]
    cx, cy = m[1] * inv, m[2] * inv
    return m[3] - m[1] * cx, m[4] - m[2] * cy, m[5] - m[1] * cy


def _moments(stack: np.ndarray) -> np.ndarray:
    """Raw image moments (m00, m10, m01, m20, m02, m11) of each image of ``stack`` (..., H, W),
    in float64 and in the image's own pixel coordinates (x right, y down)."""
    h, w = stack.shape[-2:]
    return (stack.reshape(-1, h * w) @ _monomials(h, w)).reshape(stack.shape[:-2] + (6,))


def _monomials(h: int, w: int) -> np.ndarray:
    """(h * w, 6): 1, x, y, x**2, y**2, x y at every pixel of an h x w image, row-major;
    cached for LED-sized patches, built afresh for the rare large ones (bounded memory)."""
    return _cached_monomials(h, w) if h * w <= 4096 else _build_monomials(h, w)


def _build_monomials(h: int, w: int) -> np.ndarray:
    y, x = np.mgrid[:h, :w].reshape(2, -1).astype(np.float64)
    m = np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=1)
    m.flags.writeable = False
    return m


_cached_monomials = functools.lru_cache(maxsize=64)(_build_monomials)


def lower_median(x: np.ndarray) -> float:
    """Median (lower of the two middle values for an even count) without np.median's
    overhead: called on every frame."""
    x = x.ravel()
    k = (x.size - 1) // 2
    return float(np.partition(x, k)[k])


_EDGE_VAR = 1.0 / 12.0  # variance of a uniform +-1/2 pixel


@functools.lru_cache(maxsize=8)
def _disc(r: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
