"""The whole algorithm on one complex image: pre-processing, labelled edges, both stages
over the selected left-view edges, and 3-D points of every pair (paper eqs. 12-19)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from psvs_sim.experiments.edges.labels import EdgeSet, label_edges
from psvs_sim.experiments.edges.matching import EdgeMatch, match_automatic, match_selected
from psvs_sim.experiments.edges.params import CorrespondenceParams, disparity_range_for, epipolar_band_for
from psvs_sim.experiments.edges.preprocess import ROBERTS_OFFSET_PX, EdgeImage, PreprocessParams, as_gray, preprocess
from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.edges.stage1 import MATCHED
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.reconstruction import reconstruct


#: Default working range of depths (m): the paper's accuracy tests span 0.4-1.3 m; the far
#: limit leaves room for scenes behind the work piece.
WORKING_RANGE_M = (0.4, 3.0)


@dataclass(frozen=True)
class EdgeRun:
    """Everything one run produced. ``points_cam[i]`` (M_i, 3) metres belongs to ``matches[i]``."""

    edge_image: EdgeImage
    params: CorrespondenceParams
    edges: EdgeSet
    matches: list[EdgeMatch]
    points_cam: list[np.ndarray]

    @property
    def matched(self) -> list[int]:
        return [i for i, m in enumerate(self.matches) if m.status == MATCHED]

    def all_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pairs (M, 5), points (M, 3), index of the match (M,)) over all matched edges."""
        idx = [np.full(len(m.pairs), i) for i, m in enumerate(self.matches)]
        if not idx:
            return np.zeros((0, 5)), np.zeros((0, 3)), np.zeros(0, np.int64)
        return (np.concatenate([m.pairs for m in self.matches]), np.concatenate(self.points_cam),
                np.concatenate(idx).astype(np.int64))


def run_edges(
    image,
    config: PSVSConfig,
    corr: CorrespondenceParams = CorrespondenceParams(),
    prep: PreprocessParams = PreprocessParams(),
    selected_pixels=None,
    min_edge_pixels: int = 8,
    working_range_m: tuple[float, float] = WORKING_RANGE_M,
) -> EdgeRun:
    """Run the algorithm on a complex image. ``selected_pixels`` (K, 2) of (u, v) picks
    left-view edges semi-automatically; None runs the automatic procedure. An epipolar
    band and a disparity interval of None are set from the configuration for the working
    range of depths ``working_range_m`` (camera frame, metres)."""
    gray = as_gray(image)
    if gray.shape != (config.height_px, config.width_px):
        raise InvalidInputError(
            f"image is {gray.shape[1]}x{gray.shape[0]} px but the PSVS configuration is {config.width_px}x{config.height_px} px"
        )
    if corr.epipolar_band_px is None:
        corr = dataclasses.replace(corr, epipolar_band_px=epipolar_band_for(config, working_range_m[0]))
    if corr.min_disparity_px is None and corr.max_disparity_px is None:
        lo, hi = disparity_range_for(config, *working_range_m)
        corr = dataclasses.replace(corr, min_disparity_px=lo, max_disparity_px=hi)
    edge_image = preprocess(gray, prep)
    edges = label_edges(edge_image.binary, min_edge_pixels)
    if selected_pixels is None:
        matches = match_automatic(edges, corr, offset_px=ROBERTS_OFFSET_PX)
    else:
        matches = match_selected(edges, selected_pixels, corr, offset_px=ROBERTS_OFFSET_PX)
    points = [reconstruct(config, m.pairs[:, 0:2], m.pairs[:, 2:4]) if len(m.pairs) else np.zeros((0, 3)) for m in matches]
    return EdgeRun(edge_image, corr, edges, matches, points)
