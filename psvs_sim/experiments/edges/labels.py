"""Edges of a binary edge image as labelled 8-connected components, with the statistics
the correspondence criteria use (row limits, pixel count) and a curve order of their pixels."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.validation import int_in_range


@dataclass(frozen=True)
class EdgeSet:
    """Labelled edges. ``labels[v, u]`` is 0 off edges, else the edge's label 1..n.

    Per label (index 0 unused): ``top``/``bottom`` the upper and lower row limits,
    ``left``/``right`` the column limits, ``count`` the number of pixels, ``u_mean`` the
    mean column. Edges smaller than ``min_pixels`` are dropped (noise specks).
    """

    labels: np.ndarray
    top: np.ndarray
    bottom: np.ndarray
    left: np.ndarray
    right: np.ndarray
    count: np.ndarray
    u_mean: np.ndarray

    @property
    def n(self) -> int:
        return len(self.count) - 1

    @property
    def shape(self) -> tuple[int, int]:
        return self.labels.shape

    def pixels(self, label: int) -> np.ndarray:
        """(N, 2) integer (u, v) of the edge's pixels, row-major order."""
        v, u = np.nonzero(self.labels == label)
        return np.stack([u, v], axis=1)

    def check_label(self, label, name: str = "label") -> int:
        """``label`` as an int, or an InvalidInputError if no edge has it."""
        if not self.n:
            raise InvalidInputError("the edge image has no edges")
        return int_in_range(label, name, 1, self.n)


def label_edges(binary, min_pixels: int = 8) -> EdgeSet:
    """Label the 8-connected components of a binary edge image (H, W)."""
    b = np.asarray(binary)
    if b.ndim != 2:
        raise InvalidInputError(f"binary edge image must be 2-D, got shape {b.shape}")
    min_pixels = int_in_range(min_pixels, "min_pixels", 1, 10**9)
    n, lab, stats, _ = cv2.connectedComponentsWithStats((b != 0).astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    keep = np.nonzero(stats[1:, cv2.CC_STAT_AREA] >= min_pixels)[0] + 1
    remap = np.zeros(n, dtype=np.int32)
    remap[keep] = np.arange(1, len(keep) + 1, dtype=np.int32)
    labels = remap[lab]
    s = stats[np.concatenate([[0], keep])]
    count = s[:, cv2.CC_STAT_AREA].astype(np.int64)
    sum_u = np.bincount(labels.ravel(), weights=np.tile(np.arange(b.shape[1]), b.shape[0]), minlength=len(keep) + 1)
    u_mean = sum_u / np.maximum(count, 1)
    top = s[:, cv2.CC_STAT_TOP]
    left = s[:, cv2.CC_STAT_LEFT]
    return EdgeSet(
        labels=labels,
        top=top.astype(np.int64),
        bottom=(top + s[:, cv2.CC_STAT_HEIGHT] - 1).astype(np.int64),
        left=left.astype(np.int64),
        right=(left + s[:, cv2.CC_STAT_WIDTH] - 1).astype(np.int64),
        count=count,
        u_mean=u_mean,
    )


def curve_order(mask: np.ndarray) -> np.ndarray:
    """The pixels of one connected edge (bool mask) in the order of walks along it.

    The walks are the boundaries of the edge's pixel set (``cv2.findContours``, every
    pixel kept), the longest first: the outer boundary, then those of enclosed loops (an
    edge made of crossing outlines has several). Each pixel is listed at its first visit,
    so an open curve is listed from one end to the other and a closed outline once around.
    Returns (N, 2) integer (u, v).
    """
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 2), dtype=np.int64)
    walks = [c[:, 0, :].astype(np.int64) for c in sorted(contours, key=len, reverse=True)]
    # Start an open curve at an end: the boundary walk of a one-pixel-wide curve turns back
    # at its ends, i.e. where the previous and the next visited pixel coincide.
    first = walks[0]
    ends = np.nonzero(np.all(np.roll(first, 1, axis=0) == np.roll(first, -1, axis=0), axis=1))[0]
    if len(ends):
        walks[0] = np.roll(first, -int(ends[0]), axis=0)
    walk = np.concatenate(walks)
    _, at = np.unique(walk[:, 0] * (m.shape[0] + 1) + walk[:, 1], return_index=True)
    return walk[np.sort(at)]


def sample_indices(n: int, k: int) -> np.ndarray:
    """Indices of ``k`` samples equally spaced over ``n`` items (all of them if k >= n)."""
    return np.unique(np.rint(np.linspace(0, n - 1, min(k, n))).astype(np.int64))
