"""Cutting one-pixel-wide edge lines into segments: at junctions and at corners.

Where the two views of an object overlap, edges of the left view cross edges of the right
view and both become one connected edge that cannot be matched (paper Section V). The paper
then matches segments of edges (Section VI-B, Fig. 10). Cutting the lines where they cross
(junctions) and where they turn sharply (corners) makes every straight or smoothly curved
piece between crossings and corners an edge of its own; pieces that no crossing cut can
then find their partner in the other view, and the criteria still reject the others.
"""

from __future__ import annotations

import cv2
import numpy as np

from psvs_sim.experiments.edges.labels import curve_order

#: A corner turns the line by at least this angle over +-:data:`CORNER_SPAN_PX` pixels.
CORNER_ANGLE_DEG = 35.0
CORNER_SPAN_PX = 6


def split_at_junctions(lines: np.ndarray) -> np.ndarray:
    """Cut one-pixel-wide lines where three or more branches meet (crossings, T-joints):
    the junction pixels and their 8 neighbours are removed, so every segment between
    junctions becomes an edge of its own.

    A junction has three or more 0 -> 1 transitions in the ring of its 8 neighbours
    (the crossing number); a line pixel has two, a line end one.
    """
    img = np.pad(lines.astype(np.uint8), 1)
    ring = (img[:-2, 1:-1], img[:-2, 2:], img[1:-1, 2:], img[2:, 2:], img[2:, 1:-1], img[2:, :-2], img[1:-1, :-2], img[:-2, :-2])
    a = sum(((ring[i] == 0) & (ring[(i + 1) % 8] == 1)).astype(np.uint8) for i in range(8))
    junction = (img[1:-1, 1:-1] == 1) & (a >= 3)
    cut = cv2.dilate(junction.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    return lines & ~cut


def split_at_corners(lines: np.ndarray) -> np.ndarray:
    """Cut each line where it turns by :data:`CORNER_ANGLE_DEG` or more (the sharpest pixel
    of each turn, and its 8 neighbours, are removed)."""
    n, comp = cv2.connectedComponents(lines.astype(np.uint8), connectivity=8)
    cut = np.zeros(lines.shape, np.uint8)
    k = CORNER_SPAN_PX
    for label in range(1, n):
        order = curve_order(comp == label)
        if len(order) < 3 * k:
            continue
        closed = np.abs(order[-1] - order[0]).max() <= 1
        idx = np.arange(len(order))
        if closed:
            back, ahead = order[(idx - k) % len(order)], order[(idx + k) % len(order)]
        else:
            back, ahead = order[np.clip(idx - k, 0, None)], order[np.clip(idx + k, None, len(order) - 1)]
        a, b = (order - back).astype(float), (ahead - order).astype(float)
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-9)
        turn = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        if not closed:
            turn[:k] = turn[-k:] = 0.0  # the ends of an open line are not corners
        window = np.lib.stride_tricks.sliding_window_view(np.pad(turn, k, mode="wrap" if closed else "constant"), 2 * k + 1)
        peak = (turn >= CORNER_ANGLE_DEG) & (turn >= window.max(axis=1))
        cut[order[peak, 1], order[peak, 0]] = 1
    cut = cv2.dilate(cut, np.ones((3, 3), np.uint8)) > 0
    return lines & ~cut


def split_segments(lines: np.ndarray) -> np.ndarray:
    """Cut thinned edge lines at junctions, then at corners."""
    return split_at_corners(split_at_junctions(lines))
