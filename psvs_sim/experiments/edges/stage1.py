"""Stage 1 of the correspondence algorithm: the corresponding edge (paper Section V).

Direction. In psvs_sim's geometry the left (reflected) virtual camera sits at
(-b/2, 0, -b/2), so the left view of an object lies to the RIGHT of its right view in the
complex image: disparity d = u_left - u_right > 0. The corresponding edge of a left-view
edge is searched along its epipolar lines towards smaller u (``direction=-1``); the way
back, from a right-view edge, is ``direction=+1``.

The three criteria of the paper:

1. the candidate's upper and lower row limits equal the initial edge's within
   ``row_deviation_px``;
2. the candidate has at most ``pixel_excess_pct`` % more pixels than the initial edge;
3. the most probable candidate: ``selected_points`` pixels equally spaced along the initial
   edge each scan their epipolar line (``epipolar_band_px`` rows either side, for the
   vertical disparity of case 1), candidate edge pixels are counted in a matrix of
   counters by distance, and the distance with the largest population wins. The candidate
   pixels found at that distance are the seeds, propagated as 4-neighbours over the
   candidate edge.

Departures from the paper, each to report a result it would otherwise get wrong silently:
the counters pool distances within ``distance_tolerance_px`` (a rasterised edge and its
translate differ by a pixel from row to row); two equally populated distances, or two
edges equally represented at the winning distance, are ``ambiguous`` rather than a coin
toss; and the epipolar scan is limited to the working range's disparity interval.

The initial edge itself is scanned too (on each selected pixel's own row, beyond a gap):
if it meets itself again at one distance more often than it meets any other edge, its
left- and right-view parts are one connected edge, i.e. the edges of the two views
intersect, the case in which the paper states that the algorithm cannot find
correspondences (``views_intersect``). A single view whose sides run parallel at the
scanned rows looks the same; it cannot be matched either.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from psvs_sim.experiments.edges.labels import EdgeSet, curve_order, sample_indices
from psvs_sim.experiments.edges.params import CorrespondenceParams

MATCHED = "matched"
NO_CANDIDATE = "no_candidate"
VIEWS_INTERSECT = "views_intersect"
AMBIGUOUS = "ambiguous"
INCONSISTENT = "inconsistent"
NO_PAIRS = "no_pairs"
STATUSES = (MATCHED, NO_CANDIDATE, VIEWS_INTERSECT, AMBIGUOUS, INCONSISTENT, NO_PAIRS)
#: The initial edge is taken for a merge of both views' edges when, at one distance, it
#: meets itself again from at least this fraction of the selected pixels (and from at least
#: two of them, and from no fewer than any other edge).
SELF_REPEAT_FRACTION = 0.25


@dataclass(frozen=True)
class Stage1Result:
    """Outcome of stage 1 for one initial edge.

    ``population[d]`` is the number of selected pixels whose epipolar line meets a
    candidate edge pixel at distance ``d`` (index 0 unused), the paper's matrix of counters
    summed over selected pixels; ``counters`` is that matrix itself (selected x distance).
    ``seeds`` (K, 2) integer (u, v); ``mask`` the propagated corresponding edge.
    """

    status: str
    initial: int
    label: int | None
    distance_px: int | None
    selected: np.ndarray
    seeds: np.ndarray
    counters: np.ndarray
    message: str
    mask: np.ndarray | None = field(default=None, repr=False)

    @property
    def population(self) -> np.ndarray:
        return self.counters.sum(axis=0)


def criteria_candidates(edges: EdgeSet, initial: int, params: CorrespondenceParams, exclude=()) -> np.ndarray:
    """Boolean look-up table over labels: edges passing criteria 1 and 2 for ``initial``."""
    dev = params.row_deviation_px
    ok = (np.abs(edges.top - edges.top[initial]) <= dev) & (np.abs(edges.bottom - edges.bottom[initial]) <= dev)
    ok &= edges.count <= edges.count[initial] * (1.0 + params.pixel_excess_pct / 100.0)
    ok[0] = False
    ok[list(exclude)] = False
    ok[initial] = False
    return ok


def select_pixels(order: np.ndarray, n: int) -> np.ndarray:
    """``n`` pixels equally spaced along an edge given in curve order (fewer if it is shorter)."""
    return order[sample_indices(len(order), n)]


def epipolar_labels(edges: EdgeSet, points: np.ndarray, params: CorrespondenceParams, direction: int) -> np.ndarray:
    """Labels met along each point's epipolar band: array (P, rows, D + 1), where [..., d]
    is the label at distance d in ``direction`` (0 = none, outside the image or the
    disparity interval)."""
    h, w = edges.shape
    dmax = params.max_disparity_px or w
    d = np.arange(dmax + 1)
    band = np.arange(-params.band, params.band + 1)
    rows = points[:, 1, None] + band[None, :]
    cols = points[:, 0, None] + direction * d[None, :]
    valid = (rows[:, :, None] >= 0) & (rows[:, :, None] < h) & (cols[:, None, :] >= 0) & (cols[:, None, :] < w)
    valid &= (d >= params.d_min)[None, None, :]
    lab = edges.labels[np.clip(rows, 0, h - 1)[:, :, None], np.clip(cols, 0, w - 1)[:, None, :]]
    return np.where(valid, lab, 0)


def find_corresponding_edge(
    edges: EdgeSet, initial: int, params: CorrespondenceParams, direction: int = -1, exclude=()
) -> Stage1Result:
    """Stage 1 for one initial edge: criteria 1-3, seeds, 4-neighbour propagation."""
    initial = edges.check_label(initial, "initial edge label")
    selected = select_pixels(curve_order(edges.labels == initial), params.selected_points)
    lut = criteria_candidates(edges, initial, params, exclude)
    scan = epipolar_labels(edges, selected, params, direction)
    lab = np.where(lut[scan], scan, 0)
    hit = (lab > 0).any(axis=1)  # (P, D+1): the paper's matrix of counters, one row per selected pixel
    counters = hit.astype(np.int64)
    tol = params.distance_tolerance_px
    pooled = _pool(hit, tol).sum(axis=0)
    own = _own_hits(edges, selected, scan, initial, params, direction)
    own_pooled = _pool(own, tol).sum(axis=0)

    def result(status, message, label=None, dist=None, seeds=None, mask=None):
        seeds = np.zeros((0, 2), dtype=np.int64) if seeds is None else seeds
        return Stage1Result(status, initial, label, dist, selected, seeds, counters, message, mask)

    best = int(pooled.max(initial=0))
    own_best = int(own_pooled.max(initial=0))
    if own_best >= max(best, 2, int(np.ceil(SELF_REPEAT_FRACTION * len(selected)))):
        d_own = int(np.argmax(own_pooled))
        return result(
            VIEWS_INTERSECT,
            f"{own_best} of {len(selected)} selected pixels find the initial edge itself {d_own} px away, more than "
            f"any other edge ({best}): the edges of the left and right views intersect, so this edge cannot be "
            "matched (paper Section V)",
            dist=d_own,
        )
    if best == 0:
        return result(NO_CANDIDATE, "no candidate edge pixel on the epipolar lines of the selected pixels")
    raw = counters.sum(axis=0)
    dstar, rivals = _peak(pooled, raw)
    if len(rivals):
        return result(
            AMBIGUOUS, f"distances {dstar} and {int(rivals[0])} px have the same largest population {best}", dist=dstar
        )
    window = np.abs(np.arange(lab.shape[2]) - dstar) <= tol
    win_lab = lab[:, :, window]
    votes = {int(l): int((win_lab == l).any(axis=(1, 2)).sum()) for l in np.unique(win_lab[win_lab > 0])}
    top_votes = max(votes.values())
    leaders = [l for l, v in votes.items() if v == top_votes]
    if len(leaders) > 1:
        return result(AMBIGUOUS, f"edges {leaders} are equally probable at distance {dstar} px", dist=dstar)
    label = leaders[0]
    p, r, k = np.nonzero(win_lab == label)
    dk = np.nonzero(window)[0][k]
    seeds_uv = np.stack([selected[p, 0] + direction * dk, selected[p, 1] + r - params.band], axis=1)
    seeds_uv = np.unique(seeds_uv, axis=0)
    mask = propagate_seeds(edges.labels == label, seeds_uv)
    return result(MATCHED, f"{len(seeds_uv)} seed(s) at distance {dstar} px", label, dstar, seeds_uv, mask)


def _peak(pooled: np.ndarray, raw: np.ndarray) -> tuple[int, np.ndarray]:
    """The winning distance and the rival distances of equal population.

    The distances of largest pooled population form runs; the run holding the largest raw
    population wins (a thick edge's run is a few pixels long), its distance of largest raw
    population is the winner, and any other run is a rival: two edges equally probable.
    """
    top = pooled == pooled.max()
    starts = np.nonzero(top & ~np.concatenate([[False], top[:-1]]))[0]
    ends = np.nonzero(top & ~np.concatenate([top[1:], [False]]))[0]
    best_run = int(np.argmax([raw[a : b + 1].max() for a, b in zip(starts, ends)]))
    a, b = starts[best_run], ends[best_run]
    dstar = int(a + np.argmax(raw[a : b + 1]))
    return dstar, np.delete(starts, best_run)


def _own_hits(edges: EdgeSet, selected: np.ndarray, scan: np.ndarray, initial: int, params: CorrespondenceParams,
              direction: int) -> np.ndarray:
    """(P, D+1): the initial edge met again on each selected pixel's own row, beyond the
    run of edge pixels the selected pixel sits on (its thickness or horizontal run, however
    long, and whatever the disparity interval). Other rows of the band are left out: there a
    slanted edge's own staircase continues."""
    own = edges.labels == initial
    run = np.zeros(len(selected), dtype=np.int64)
    for k, (u, v) in enumerate(selected):
        line = own[v, u::direction] if direction > 0 else own[v, u::-1]
        run[k] = np.argmin(np.append(line, False))  # length of the run starting at the pixel itself
    row = scan[:, params.band, :] == initial
    beyond = np.arange(row.shape[1])[None, :] >= run[:, None]
    return row & beyond


def _pool(hit: np.ndarray, tol: int) -> np.ndarray:
    """Per selected pixel: a hit within ``tol`` of each distance (a 1-D dilation)."""
    if tol == 0:
        return hit
    out = hit.copy()
    for s in range(1, tol + 1):
        out[:, s:] |= hit[:, :-s]
        out[:, :-s] |= hit[:, s:]
    return out


def propagate_seeds(edge_mask: np.ndarray, seeds_uv: np.ndarray) -> np.ndarray:
    """The pixels of ``edge_mask`` reached from the seeds through 4-neighbour steps."""
    _, comp = cv2.connectedComponents(edge_mask.astype(np.uint8), connectivity=4)
    reached = np.unique(comp[seeds_uv[:, 1], seeds_uv[:, 0]])
    reached = reached[reached > 0]
    return np.isin(comp, reached)
