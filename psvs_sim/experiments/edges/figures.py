"""Images people look at: the selected left-view edges (Fig. 8(c)), the detected right-view
edges with lines joining corresponding pairs (Figs. 8(d), 10(d)), and the disparity map
(Fig. 9).

Colours: every pair of corresponding edges shares one colour (the paper colours the
detected edge with the initial edge's colour); edges no correspondence was found for are
drawn by status: red where the two views' edges intersect, orange where the choice was
ambiguous or inconsistent, light grey where no candidate (or no pixel pair) was found;
edges never tried as left-view edges stay dark grey.
"""

from __future__ import annotations

import cv2
import numpy as np
from matplotlib.figure import Figure

from psvs_sim.experiments.edges.labels import sample_indices
from psvs_sim.experiments.edges.pipeline import EdgeRun
from psvs_sim.experiments.edges.stage1 import AMBIGUOUS, INCONSISTENT, MATCHED, VIEWS_INTERSECT

_EDGE_GREY = (90, 90, 90)
_UNMATCHED_GREY = (170, 170, 170)
_STATUS_COLOURS = {VIEWS_INTERSECT: (230, 40, 40), AMBIGUOUS: (255, 150, 0), INCONSISTENT: (255, 150, 0)}
# Distinct colours for matched pairs (no red or orange: those mean "cannot match").
_PAIR_COLOURS = [(0, 200, 255), (80, 255, 80), (255, 80, 255), (255, 255, 60), (120, 140, 255), (0, 255, 190),
                 (200, 255, 140), (255, 170, 220)]


def _canvas(run: EdgeRun) -> np.ndarray:
    img = np.zeros(run.edges.shape + (3,), np.uint8)
    img[run.edges.labels > 0] = _EDGE_GREY
    return img


def _pair_colour(k: int) -> tuple[int, int, int]:
    return _PAIR_COLOURS[k % len(_PAIR_COLOURS)]


def selection_image(run: EdgeRun) -> np.ndarray:
    """RGB image like Fig. 8(c): the edge image, each selected left-view edge in its colour."""
    img = _canvas(run)
    k = 0
    for m in run.matches:
        if m.status == MATCHED:
            colour = _pair_colour(k)
            k += 1
        else:
            colour = _STATUS_COLOURS.get(m.status, _UNMATCHED_GREY)
        img[run.edges.labels == m.left] = colour
    return img


def correspondence_image(run: EdgeRun, max_lines: int = 100) -> np.ndarray:
    """RGB image like Figs. 8(d), 10(d): both edges of every pair in the pair's colour and
    up to ``max_lines`` lines per pair (equally spaced) joining corresponding points."""
    img = selection_image(run)
    k = 0
    for m in run.matches:
        if m.status != MATCHED:
            continue
        colour = _pair_colour(k)
        k += 1
        n = len(m.pairs)
        line = tuple(int(0.6 * c + 0.4 * 255) for c in colour)
        for i in sample_indices(n, max_lines) if n else []:
            ul, vl, ur, vr = m.pairs[i, :4]
            cv2.line(img, (int(round(ul)), int(round(vl))), (int(round(ur)), int(round(vr))), line, 1, cv2.LINE_AA)
        # The edges on top of their lines.
        img[m.stage1.mask] = colour
        img[run.edges.labels == m.left] = colour
    return img


def disparity_map_figure(run: EdgeRun, title: str = "disparity map") -> Figure:
    """Fig. 9: the left-view points of all pairs at their pixel positions, coloured by disparity."""
    pairs, _, _ = run.all_pairs()
    h, w = run.edges.shape
    fig = Figure(figsize=(7.0, 5.6))
    ax = fig.add_subplot(1, 1, 1)
    if len(pairs):
        sc = ax.scatter(pairs[:, 0], pairs[:, 1], c=pairs[:, 4], s=6, cmap="viridis")
        fig.colorbar(sc, ax=ax, label="disparity u_left - u_right (px)")
    else:
        ax.text(0.5, 0.5, "no corresponding pairs", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("u left view (px)")
    ax.set_ylabel("v left view (px)")
    ax.set_title(f"{title}: {len(pairs)} points")
    return fig
