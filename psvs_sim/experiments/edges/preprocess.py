"""Pre-processing of a complex image into a binary edge image (paper Section VI-B).

The paper's two recipes differ in order:

- pliers (Fig. 8): median filter -> binary image with a threshold chosen from the
  histogram (T = 92) -> Roberts edge detection (``order="threshold_first"``);
- cluttered scene (Fig. 10): mean filter -> Roberts on the grey image -> binary image of
  the gradient magnitude with T = 8 (``order="edges_first"``).

When no threshold is given, Otsu's method picks it from the histogram (of the grey image,
or of the gradient magnitude in ``edges_first`` order).

The Roberts cross at pixel (u, v) compares (u, v) with (u+1, v+1) and (u+1, v) with
(u, v+1): it is the gradient at the pixel corner (u + 1/2, v + 1/2). Edge pixels are
therefore located there (:data:`ROBERTS_OFFSET_PX`), which removes a half-pixel bias from
every coordinate handed to the reconstruction.

The binary edges are then thinned to one-pixel-wide lines (``thin``; a thresholded
gradient is a band a few pixels wide), optionally cut into segments at crossings and corners (``segments``, see
:mod:`psvs_sim.experiments.edges.segments`), and every diagonal-only contact between edge pixels is bridged by one pixel, so that an
edge is both an 8-connected and a 4-connected set: the seed propagation "as four-neighbour
pixels" of the paper then covers the whole 8-connected edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from psvs_sim.experiments.edges.segments import split_segments
from psvs_sim.errors import InvalidInputError
from psvs_sim.validation import int_in_range

#: Location of a Roberts edge pixel relative to its integer index, in pixels (u and v).
ROBERTS_OFFSET_PX = 0.5

_ROBERTS_1 = np.array([[1.0, 0.0], [0.0, -1.0]], dtype=np.float32)
_ROBERTS_2 = np.array([[0.0, 1.0], [-1.0, 0.0]], dtype=np.float32)

FILTERS = ("median", "mean", "none")
ORDERS = ("threshold_first", "edges_first")


@dataclass(frozen=True)
class PreprocessParams:
    """How a complex image becomes a binary edge image.

    ``threshold`` (0..255 grey levels, or gradient magnitude levels in ``edges_first``
    order) of None means Otsu's choice from the histogram.
    """

    filter: str = "median"
    ksize: int = 3
    threshold: float | None = None
    order: str = "threshold_first"
    thin: bool = True
    segments: bool = False

    def __post_init__(self):
        if self.filter not in FILTERS:
            raise InvalidInputError(f"filter must be one of {FILTERS}, got {self.filter!r}")
        if self.order not in ORDERS:
            raise InvalidInputError(f"order must be one of {ORDERS}, got {self.order!r}")
        k = int_in_range(self.ksize, "ksize", 1, 31)
        if k % 2 == 0:
            raise InvalidInputError(f"ksize must be odd, got {k}")
        if self.segments and not self.thin:
            raise InvalidInputError("segments needs thin=True (junctions and corners are found on one-pixel-wide lines)")
        if self.threshold is not None and not (np.isfinite(self.threshold) and 0 <= self.threshold <= 510):
            raise InvalidInputError(f"threshold must be None (Otsu) or a level in [0, 510], got {self.threshold!r}")


#: The paper's pre-processing of each experiment (Section VI-B): pliers, median filter then
#: a histogram threshold then Roberts; cluttered scene, mean filter then Roberts then T = 8.
RECIPES = {
    "pliers": PreprocessParams(filter="median", order="threshold_first", threshold=None),
    "cluttered": PreprocessParams(filter="mean", order="edges_first", threshold=8),
}


@dataclass(frozen=True)
class EdgeImage:
    """A binary edge image (bool, H x W) and the threshold that made it."""

    binary: np.ndarray
    threshold: float


def as_gray(image) -> np.ndarray:
    """A uint8 grey image from a uint8 grey (H, W) or RGB (H, W, 3) image."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise InvalidInputError(f"image must be uint8, got {img.dtype}")
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    if img.ndim != 2:
        raise InvalidInputError(f"image must have shape (H, W) or (H, W, 3), got {img.shape}")
    if min(img.shape) < 4:
        raise InvalidInputError(f"image is too small for edge detection: {img.shape}")
    return img


def smooth(gray: np.ndarray, kind: str, ksize: int) -> np.ndarray:
    if kind == "median" and ksize > 1:
        return cv2.medianBlur(gray, ksize)
    if kind == "mean" and ksize > 1:
        return cv2.blur(gray, (ksize, ksize), borderType=cv2.BORDER_REPLICATE)
    return gray


def roberts(image: np.ndarray) -> np.ndarray:
    """Roberts cross gradient magnitude |g1| + |g2| (float32), located at pixel corners.

    ``filter2D`` correlates with its kernel anchored at the top-left element, so
    ``out[v, u]`` combines pixels (u, v), (u+1, v), (u, v+1), (u+1, v+1); the last row and
    column, which would need pixels outside the image, are set to 0.
    """
    f = image.astype(np.float32)
    g1 = cv2.filter2D(f, -1, _ROBERTS_1, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
    g2 = cv2.filter2D(f, -1, _ROBERTS_2, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
    mag = np.abs(g1) + np.abs(g2)
    mag[-1, :] = 0.0
    mag[:, -1] = 0.0
    return mag


def otsu_threshold(values: np.ndarray) -> float:
    """Otsu's threshold of non-negative values (grey levels or gradient magnitudes)."""
    v = np.clip(np.rint(values), 0, 255).astype(np.uint8)
    t, _ = cv2.threshold(v, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return float(t)


def thin(binary: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning (Commun. ACM 27(3), 1984) of a binary image to one-pixel-wide lines.

    A thresholded gradient is a band a few pixels wide; its centre line is where the edge
    is, and one pixel per edge and row keeps the pairs of stage 2 from mixing the two sides
    of a band. Each pass peels boundary pixels that are neither line ends (fewer than two
    neighbours) nor needed for connectivity (exactly one 0->1 transition around them).
    """
    img = np.pad(binary.astype(np.uint8), 1)
    while True:
        changed = False
        for step in (0, 1):
            p2, p3, p4 = img[:-2, 1:-1], img[:-2, 2:], img[1:-1, 2:]
            p5, p6, p7 = img[2:, 2:], img[2:, 1:-1], img[2:, :-2]
            p8, p9 = img[1:-1, :-2], img[:-2, :-2]
            ring = (p2, p3, p4, p5, p6, p7, p8, p9, p2)
            n = p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9
            a = sum(((ring[i] == 0) & (ring[i + 1] == 1)).astype(np.uint8) for i in range(8))
            if step == 0:
                side = (p2 * p4 * p6 == 0) & (p4 * p6 * p8 == 0)
            else:
                side = (p2 * p4 * p8 == 0) & (p2 * p6 * p8 == 0)
            peel = (img[1:-1, 1:-1] == 1) & (n >= 2) & (n <= 6) & (a == 1) & side
            if peel.any():
                img[1:-1, 1:-1][peel] = 0
                changed = True
        if not changed:
            return img[1:-1, 1:-1].astype(bool)


def bridge_diagonals(binary: np.ndarray) -> np.ndarray:
    """Add one pixel to every diagonal-only contact, so 8-connected sets become 4-connected."""
    b = binary.copy()
    a = b[:-1, :-1]
    d = b[1:, 1:]
    right = b[:-1, 1:]
    down = b[1:, :-1]
    # "\" diagonal (p and p+(1,1)) with neither bridge: set the pixel to the right of p.
    need = a & d & ~right & ~down
    # "/" diagonal (p+(1,0) and p+(0,1)) with neither bridge: set p itself.
    need2 = right & down & ~a & ~d
    b[:-1, 1:] |= need
    b[:-1, :-1] |= need2
    return b


def preprocess(image, params: PreprocessParams = PreprocessParams()) -> EdgeImage:
    """Filter, threshold and Roberts-detect a complex image into a 4-connected binary edge image."""
    gray = smooth(as_gray(image), params.filter, params.ksize)
    if params.order == "threshold_first":
        t = otsu_threshold(gray) if params.threshold is None else float(params.threshold)
        mask = (gray > t).astype(np.float32)
        binary = roberts(mask) > 0
    else:
        mag = roberts(gray)
        t = otsu_threshold(mag) if params.threshold is None else float(params.threshold)
        binary = mag > t
    if params.thin:
        binary = thin(binary)
    if params.segments:
        binary = split_segments(binary)
    return EdgeImage(binary=bridge_diagonals(binary), threshold=t)
