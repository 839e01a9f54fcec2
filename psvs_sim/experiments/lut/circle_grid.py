"""Circle-grid detection and indexing of the look-up-table calibration (thesis Algorithm 2,
Sec. 3.11, Figs. 3.18-3.20), with OpenCV.

Steps on one image: select the colour band of the illumination; mask the background
(pixels outside the region of interest set to black); invert (black circles become bright
blobs); threshold (Otsu); find contours with their holes (``RETR_CCOMP``); reject contours by
size (board edges, the lost band and the background are large, noise is small) and
circles cut by the image border or the mask (biased centroids); the
reference circle is the one with a hole (its white centre mark) -- the mark itself is a
hole and never a circle. Centres are grey-level centroids over each contour. The image is
split into its left and right halves at the dark band along the prism apex; in each half
the centres are linked into a grid by walking from the reference circle to its four
neighbours with locally updated grid vectors (the prism distorts the grid smoothly), which
indexes them (i, j) so that equal indices in the two halves are the same target circle.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from psvs_sim.errors import InvalidInputError

CHANNELS = {"red": 0, "green": 1, "blue": 2}


@dataclass
class CircleDetections:
    centres: np.ndarray  # (N, 2) u, v px
    areas: np.ndarray  # (N,) px^2
    reference: int | None  # index into centres of the marked circle, or None


def select_band(image: np.ndarray, band: str) -> np.ndarray:
    """Algorithm 2, A: the colour channel of the illumination as float32."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InvalidInputError(f"image must be an (H, W, 3) RGB array, got shape {img.shape}")
    if band not in CHANNELS:
        raise InvalidInputError(f"band must be one of {list(CHANNELS)}, got {band!r}")
    return img[:, :, CHANNELS[band]].astype(np.float32)


def find_split(band_img: np.ndarray, dark_fraction: float = 0.25) -> float:
    """Column (px) of the middle of the dark band along the prism apex: the median over rows of
    the middle of the dark run nearest the image centre."""
    img = np.asarray(band_img, dtype=np.float32)
    H, W = img.shape
    bright = np.percentile(img, 95)
    if bright <= 0:
        raise InvalidInputError("image band is black: no illumination in this band?")
    mids = []
    c = W // 2
    for row in img[:: max(H // 60, 1)]:
        dark = row < dark_fraction * bright
        if not dark[c]:
            continue
        lo = c - int(np.argmin(dark[c::-1])) if not dark[: c + 1].all() else 0
        hi = c + int(np.argmin(dark[c:])) if not dark[c:].all() else W
        mids.append(0.5 * (lo + hi))
    if len(mids) < 3:
        raise InvalidInputError("no dark band along the prism apex near the image centre: not a prism image?")
    return float(np.median(mids))


def detect_circles(band_img: np.ndarray, mask: np.ndarray | None = None, min_area_px: float = 6.0,
                   max_area_px: float | None = None) -> CircleDetections:
    """Algorithm 2, B-D and locateCircleCentres on one band image (float, bright board)."""
    img = np.asarray(band_img, dtype=np.float32)
    if img.ndim != 2 or not np.all(np.isfinite(img)):
        raise InvalidInputError("band image must be a finite 2-D array")
    H, W = img.shape
    max_area_px = 0.01 * H * W if max_area_px is None else max_area_px
    work = np.clip(img, 0, 255).astype(np.uint8)
    if mask is not None:
        work = np.where(mask, work, 0).astype(np.uint8)  # B: background masked out (black)
    inv = 255 - work  # C
    t, binary = cv2.threshold(inv, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)  # D
    contours, hier = cv2.findContours(binary, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hier is None:
        return CircleDetections(np.zeros((0, 2)), np.zeros(0), None)
    hier = hier[0]
    lo = float(np.median(inv[binary == 0])) if np.any(binary == 0) else 0.0
    hi = float(np.median(inv[binary > 0]))
    centres, areas, has_hole = [], [], []
    for k, cnt in enumerate(contours):
        if hier[k][3] >= 0:  # a hole: the reference mark (or a hole in the background region)
            continue
        area = cv2.contourArea(cnt)
        if not (min_area_px <= area <= max_area_px):
            continue  # board edges, lost band, background (large); noise (small)
        x, y, w, h = cv2.boundingRect(cnt)
        x0, y0, x1, y1 = max(x - 2, 0), max(y - 2, 0), min(x + w + 2, W), min(y + h + 2, H)
        if x == 0 or y == 0 or x + w == W or y + h == H or (mask is not None and not np.all(mask[y0:y1, x0:x1])):
            continue  # cut by the image border or the mask: its centroid would be biased
        m = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.drawContours(m, [cnt - [x0, y0]], -1, 1, thickness=-1)
        m = cv2.dilate(m, np.ones((3, 3), np.uint8))
        wgt = np.clip((inv[y0:y1, x0:x1].astype(np.float32) - lo) / max(hi - lo, 1.0), 0.0, 1.0) * m
        child = hier[k][2]
        if child >= 0:
            cv2.drawContours(m, contours, child, 1, thickness=-1, offset=(-x0, -y0))
            wgt = np.where(m > 0, np.maximum(wgt, 0.0), 0.0)
        s = wgt.sum()
        if s <= 0:
            continue
        vv, uu = np.mgrid[y0:y1, x0:x1]
        centres.append(((wgt * uu).sum() / s, (wgt * vv).sum() / s))
        areas.append(area)
        has_hole.append(child >= 0 and cv2.contourArea(contours[child]) >= 0.03 * area)
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    ref = [i for i, hh in enumerate(has_hole) if hh]
    if len(ref) > 1:  # keep the biggest-holed circle nearest the median size
        med = np.median(areas)
        ref = [min(ref, key=lambda i: abs(areas[i] - med))]
    return CircleDetections(centres, np.asarray(areas, dtype=float), ref[0] if ref else None)


def index_grid(centres: np.ndarray, reference: int, tol: float = 0.3) -> dict[tuple[int, int], np.ndarray]:
    """Link ``centres`` into a grid from ``reference`` (index (0, 0)): {(i, j): (u, v)}, i along +u, j along +v.

    Raises InvalidInputError when the grid cannot be indexed: no neighbours of the reference,
    or two different walks reaching one circle with different indices."""
    pts = np.asarray(centres, dtype=float)
    if reference is None or not 0 <= reference < len(pts):
        raise InvalidInputError("grid cannot be indexed: no reference circle (the marked one) was detected")
    tree = cKDTree(pts)
    k = min(9, len(pts))
    if k < 3:
        raise InvalidInputError(f"grid cannot be indexed: only {len(pts)} circles detected")
    dist, nn = tree.query(pts[reference], k=k)
    d = pts[nn[1:]] - pts[reference]
    horiz = [v for v in d if abs(v[0]) > 2 * abs(v[1])]
    vert = [v for v in d if abs(v[1]) > 2 * abs(v[0])]
    if not horiz or not vert:
        raise InvalidInputError("grid cannot be indexed: the reference circle has no horizontal and vertical neighbours")
    a_u = min(horiz, key=lambda v: np.hypot(*v))
    a_u = a_u if a_u[0] > 0 else -a_u
    a_v = min(vert, key=lambda v: np.hypot(*v))
    a_v = a_v if a_v[1] > 0 else -a_v
    owner = {reference: (0, 0)}
    grid = {(0, 0): pts[reference]}
    queue = [(reference, (0, 0), a_u, a_v)]
    while queue:
        node, (i, j), au, av = queue.pop()
        p = pts[node]
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            step = au * di if di else av * dj
            r = tol * min(np.hypot(*au), np.hypot(*av))
            dd, cand = tree.query(p + step, k=1)
            if dd > r:
                continue
            idx = (i + di, j + dj)
            if cand in owner:
                if owner[cand] != idx:
                    raise InvalidInputError(f"grid cannot be indexed: circle at {pts[cand].round(1)} reached as {owner[cand]} and {idx}")
                continue
            if idx in grid:
                raise InvalidInputError(f"grid cannot be indexed: two circles claim index {idx}")
            owner[cand] = idx
            grid[idx] = pts[cand]
            new = pts[cand] - p
            queue.append((cand, idx, (new * di) if di else au, (new * dj) if dj else av))
    return grid


@dataclass
class HalfGrids:
    left: dict
    right: dict
    split_u: float


def grids_from_image(image: np.ndarray, band: str, roi: np.ndarray | None = None, **detect_kw) -> HalfGrids:
    """Algorithm 2 on one RGB image: both halves' indexed grids. Raises InvalidInputError for a
    band with no detected circles, a half without its reference circle or an unindexable grid."""
    b = select_band(image, band)
    split = find_split(b)
    H, W = b.shape
    u = np.arange(W)[None, :]
    out = {}
    for name, m in (("left", u < split), ("right", u > split)):
        mask = np.broadcast_to(m, (H, W)) if roi is None else (np.broadcast_to(m, (H, W)) & roi)
        det = detect_circles(b, mask, **detect_kw)
        if len(det.centres) == 0:
            raise InvalidInputError(f"no circles detected in the {name} half of the {band} band")
        if det.reference is None:
            raise InvalidInputError(f"grid cannot be indexed: no reference circle in the {name} half of the {band} band")
        out[name] = index_grid(det.centres, det.reference)
    return HalfGrids(out["left"], out["right"], split)
