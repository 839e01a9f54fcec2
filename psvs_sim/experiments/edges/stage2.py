"""Stage 2 of the correspondence algorithm: corresponding points of a pair of edges.

``pairs`` pixels equally spaced along the left-view edge (in curve order) are mapped one by
one to the right-view edge: the candidates are the right-edge pixels on the epipolar band
within the disparity interval.

Two passes, because the epipolar line decides a pixel's partner only where the edge
crosses it: where the edge runs nearly along the row (less than
:data:`MIN_CROSSING_ANGLE_DEG` off it), a one-pixel step of the staircase moves the
partner by several pixels, and along a horizontal run every pixel is as good as any other.

1. Crossing pixels (those of steeper edges), walked along the edge from the one nearest the stage-1 distance: the
   candidate whose disparity is closest to the previous pair's is taken, if it differs by
   at most ``1 + distance_tolerance_px`` plus ``disparity_gradient_limit`` times their
   distance along the edge (figural continuity).
2. Flatter pixels take the disparity interpolated between the crossing pairs either side
   along the curve, if those are at most :data:`MAX_GAP_PX` apart, and the candidate
   nearest to it, within :data:`FLAT_SLACK_PX`. A longer flat stretch (the aperture problem: its
   disparity cannot be observed along the row) and the ends of an open edge beyond its last
   crossing pair stay unmatched.

A pixel with no acceptable candidate stays unmatched rather than being paired with a wrong
pixel.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.experiments.edges.labels import curve_order, sample_indices
from psvs_sim.experiments.edges.params import CorrespondenceParams

#: Columns of the pair matrix (pixels; image coordinates).
PAIR_COLUMNS = ("u_left_px", "v_left_px", "u_right_px", "v_right_px", "disparity_px")
#: The epipolar line (a row) decides a pixel's partner well where the edge crosses it at
#: this angle at least; flatter edges take interpolated disparities.
MIN_CROSSING_ANGLE_DEG = 30.0
#: Half the span along the curve over which an edge's tangent is measured (px).
TANGENT_SPAN_PX = 4
#: Longest gap along the curve (px) across which disparities are interpolated.
MAX_GAP_PX = 60
#: A flat pixel's partner must lie this close to the interpolated disparity (px): along a
#: run every pixel is a candidate, so a farther one means the run is not there.
FLAT_SLACK_PX = 1.0


def corresponding_pairs(
    left_mask: np.ndarray, right_mask: np.ndarray, start_distance_px: int, params: CorrespondenceParams
) -> tuple[np.ndarray, int]:
    """Map equally spaced left-edge pixels to the right edge.

    Returns (pairs (M, 5) float in :data:`PAIR_COLUMNS` order with integer pixel indices,
    number of requested points left unmatched). The disparity column is u_left - u_right.
    """
    order = curve_order(left_mask)
    at_order = sample_indices(len(order), params.pairs)
    points = order[at_order]
    if not len(points):
        return np.zeros((0, 5)), 0
    h, w = right_mask.shape
    dmax = params.max_disparity_px or w
    band = params.band
    right_rows = _columns_by_row(right_mask)
    cands = []
    for u, v in points:
        rows = range(max(v - band, 0), min(v + band, h - 1) + 1)
        d = np.concatenate([u - right_rows[r] for r in rows])
        r = np.concatenate([np.full(len(right_rows[r]), r) for r in rows])
        keep = (d >= params.d_min) & (d <= dmax)
        cands.append((d[keep], r[keep]))
    crossing = _crosses_rows(order, at_order)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    slack = 1.0 + params.distance_tolerance_px
    chosen: dict[int, tuple[int, int]] = {}

    def nearest(i, pred):
        d, r = cands[i]
        if not len(d):
            return None
        # Nearest to the prediction, then nearest to the selected pixel's own row.
        j = int(np.argmin(np.abs(d - pred) * (2 * band + 2) + np.abs(r - points[i, 1])))
        return int(d[j]), int(r[j])

    idx = np.nonzero(crossing)[0]
    gap0 = [np.abs(cands[i][0] - start_distance_px).min() if len(cands[i][0]) else np.inf for i in idx]
    if len(idx) and np.isfinite(min(gap0)):
        i0 = int(idx[int(np.argmin(gap0))])
        for walk in (idx[idx >= i0], idx[idx <= i0][::-1]):
            pred, at = float(start_distance_px), arc[i0]
            for i in walk:
                c = nearest(i, pred)
                if c is not None and abs(c[0] - pred) <= slack + params.disparity_gradient_limit * abs(arc[i] - at):
                    chosen[int(i)] = c
                    pred, at = float(c[0]), arc[i]
    closed = len(order) > 2 and np.abs(order[-1] - order[0]).max() <= 1
    for i, pred in list(_interpolated(len(order), at_order, chosen, closed)):
        if crossing[i]:
            continue
        c = nearest(i, pred)
        if c is not None and abs(c[0] - pred) <= FLAT_SLACK_PX:
            chosen[i] = c
    rows = [(points[i, 0], points[i, 1], points[i, 0] - chosen[i][0], chosen[i][1], chosen[i][0]) for i in sorted(chosen)]
    pairs = np.asarray(rows, dtype=np.float64).reshape(-1, 5)
    return pairs, len(points) - len(pairs)


def _interpolated(order_len: int, at: np.ndarray, chosen: dict, closed: bool):
    """(sample, disparity) for the samples between two chosen ones at most
    :data:`MAX_GAP_PX` apart along the curve, linear in the position along the curve (along
    a straight 3-D edge 1/Z', hence the disparity, is linear along its image). Longer gaps,
    and the ends of an open curve beyond its first and last chosen sample, get nothing."""
    known = sorted(chosen)
    gaps = list(zip(known[:-1], known[1:]))
    if closed and len(known) > 1:
        gaps.append((known[-1], known[0]))  # across the start of a closed outline
    for a, b in gaps:
        pa, pb = int(at[a]), int(at[b])
        if pb <= pa:
            pb += order_len
        if pb - pa > MAX_GAP_PX:
            continue
        da, db = chosen[a][0], chosen[b][0]
        i = (a + 1) % len(at)
        while i != b:
            p = int(at[i]) if int(at[i]) >= pa else int(at[i]) + order_len
            yield i, da + (db - da) * (p - pa) / (pb - pa)
            i = (i + 1) % len(at)


def _columns_by_row(mask: np.ndarray) -> list[np.ndarray]:
    """Columns of the mask's pixels, row by row (ascending)."""
    v, u = np.nonzero(mask)
    cuts = np.searchsorted(v, np.arange(mask.shape[0] + 1))
    return [u[cuts[r] : cuts[r + 1]] for r in range(mask.shape[0])]


def _crosses_rows(order: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Whether the edge, at the curve positions ``at``, runs at least
    :data:`MIN_CROSSING_ANGLE_DEG` off the row (its tangent over +-:data:`TANGENT_SPAN_PX`
    pixels along the curve)."""
    lo = order[np.clip(at - TANGENT_SPAN_PX, 0, len(order) - 1)]
    hi = order[np.clip(at + TANGENT_SPAN_PX, 0, len(order) - 1)]
    du, dv = np.abs(hi - lo).T
    return dv >= np.tan(np.radians(MIN_CROSSING_ANGLE_DEG)) * du
