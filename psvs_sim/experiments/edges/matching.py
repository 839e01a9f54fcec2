"""Both stages over the selected left-view edges, automatic or semi-automatic.

Which edges are left-view edges? A complex image does not say: each edge is one view of
something. Since the left view lies to the right of the right view (u_left > u_right),

- semi-automatic: the user's pixel is, by the user's choice, on a left-view edge; it is
  propagated to its whole edge (the 8-connected component), and stage 1 searches
  towards smaller u;
- automatic: edges are taken in turn from the right-most (largest mean column) to the
  left-most; each edge not already paired is tried as a left-view edge. An edge for which
  no correspondence is found (for instance the right view of an object whose left view was
  already paired, or an edge of the right view alone) gets a status saying why. Paired edges
  leave the pool, so each edge is in at most one pair.

Every initial edge gets an :class:`EdgeMatch` with a status (see ``stage1.STATUSES``);
pairs exist only for ``matched``; ``no_pairs`` is a corresponding edge found by stage 1 of
which stage 2 could map no pixel.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from psvs_sim.experiments.edges.labels import EdgeSet
from psvs_sim.experiments.edges.params import CorrespondenceParams
from psvs_sim.experiments.edges.stage1 import INCONSISTENT, MATCHED, NO_PAIRS, Stage1Result, find_corresponding_edge
from psvs_sim.experiments.edges.stage2 import corresponding_pairs
from psvs_sim.errors import InvalidInputError


@dataclass(frozen=True)
class EdgeMatch:
    """One initial (left-view) edge: its stage-1 outcome and, when matched, its pairs.

    ``pairs`` (M, 5): u_left, v_left, u_right, v_right (image coordinates, px) and the
    disparity u_left - u_right (px); ``unmatched_points`` counts requested stage-2 points
    that found no partner.
    """

    stage1: Stage1Result
    pairs: np.ndarray
    unmatched_points: int

    @property
    def status(self) -> str:
        return self.stage1.status

    @property
    def left(self) -> int:
        return self.stage1.initial

    @property
    def right(self) -> int | None:
        return self.stage1.label


def match_edge(
    edges: EdgeSet, initial: int, params: CorrespondenceParams, exclude=(), offset_px: float = 0.0
) -> EdgeMatch:
    """Both stages for one left-view edge. ``offset_px`` is added to pixel indices to give
    image coordinates (0.5 for Roberts edges, see ``preprocess.ROBERTS_OFFSET_PX``)."""
    s1 = find_corresponding_edge(edges, initial, params, direction=-1, exclude=exclude)
    if s1.status == MATCHED and params.consistency_check:
        back = find_corresponding_edge(edges, s1.label, params, direction=+1, exclude=exclude)
        if back.status != MATCHED or back.label != s1.initial:
            found = f"edge {back.label}" if back.label is not None else back.status
            s1 = dataclasses.replace(
                s1, status=INCONSISTENT, label=None, mask=None,
                message=f"edge {s1.label} was the most probable candidate, but scanned back it finds {found}, "
                        f"not edge {s1.initial}",
            )
    if s1.status != MATCHED:
        return EdgeMatch(s1, np.zeros((0, 5)), 0)
    pairs, unmatched = corresponding_pairs(edges.labels == initial, s1.mask, s1.distance_px, params)
    if not len(pairs):
        s1 = dataclasses.replace(
            s1, status=NO_PAIRS,
            message=f"edge {s1.label} corresponds ({s1.message}), but no pixel pair could be mapped: the edge runs "
                    "along the epipolar lines, where a row does not tell its pixels apart",
        )
    pairs[:, :4] += offset_px
    return EdgeMatch(s1, pairs, unmatched)


def match_automatic(edges: EdgeSet, params: CorrespondenceParams, offset_px: float = 0.0) -> list[EdgeMatch]:
    """Every edge in turn, right-most first, as a left-view edge; paired edges leave the pool."""
    used: set[int] = set()
    results = []
    for label in np.argsort(-edges.u_mean[1:], kind="stable") + 1:
        if int(label) in used:
            continue
        m = match_edge(edges, int(label), params, exclude=used, offset_px=offset_px)
        used.add(int(label))
        if m.status == MATCHED:
            used.add(m.right)
        results.append(m)
    return results


def edge_at(edges: EdgeSet, u, v, radius_px: int = 5) -> int:
    """Semi-automatic selection: the label of the edge at pixel (u, v), or of the nearest
    edge pixel within ``radius_px``."""
    h, w = edges.shape
    try:
        u, v = int(round(float(u))), int(round(float(v)))
    except (TypeError, ValueError):
        raise InvalidInputError(f"selected pixel must be two numbers (u, v), got ({u!r}, {v!r})") from None
    if not (0 <= u < w and 0 <= v < h):
        raise InvalidInputError(f"selected pixel ({u}, {v}) is outside the {w}x{h} image")
    v0, v1 = max(v - radius_px, 0), min(v + radius_px + 1, h)
    u0, u1 = max(u - radius_px, 0), min(u + radius_px + 1, w)
    win = edges.labels[v0:v1, u0:u1]
    vv, uu = np.nonzero(win)
    if not len(vv):
        raise InvalidInputError(f"no edge pixel within {radius_px} px of the selected pixel ({u}, {v})")
    k = np.argmin((uu + u0 - u) ** 2 + (vv + v0 - v) ** 2)
    return int(win[vv[k], uu[k]])


def match_selected(
    edges: EdgeSet, pixels, params: CorrespondenceParams, offset_px: float = 0.0
) -> list[EdgeMatch]:
    """Semi-automatic: each given (u, v) pixel selects its whole edge as a left-view edge."""
    px = np.asarray(pixels, dtype=float).reshape(-1, 2) if len(pixels) else np.zeros((0, 2))
    labels = list(dict.fromkeys(edge_at(edges, u, v) for u, v in px))
    return [match_edge(edges, label, params, offset_px=offset_px) for label in labels]
