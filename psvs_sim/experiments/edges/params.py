"""Parameters of the two-stage correspondence algorithm, checked against the paper's ranges."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.optics.reconstruction import vertical_disparity
from psvs_sim.validation import int_in_range, positive

#: Paper Section V: "the range of this number is from 2 to 100" (stage 1, selected pixels).
SELECTED_POINTS_RANGE = (2, 100)
#: Paper Section V: "the range of this number is from 3 to 1000" (stage 2, pairs per edge).
PAIRS_RANGE = (3, 1000)


@dataclass(frozen=True)
class CorrespondenceParams:
    """Stage 1 (criteria 1-3) and stage 2 settings. Distances and deviations in pixels.

    - ``selected_points``: pixels equally spaced along the initial edge whose epipolar
      lines are scanned (criterion 3), 2..100.
    - ``pairs``: desired corresponding pairs per pair of edges (stage 2), 3..1000.
    - ``row_deviation_px``: permitted deviation of the candidate's upper and lower row
      limits from the initial edge's (criterion 1), >= 0.
    - ``pixel_excess_pct``: the candidate may have at most this percentage more pixels
      than the initial edge (criterion 2), >= 0.
    - ``epipolar_band_px``: rows either side of the selected pixel's row scanned as its
      epipolar line; covers the vertical disparity of construction case 1 (eq. 16), >= 0.
      None: 0 here, and :func:`psvs_sim.experiments.edges.pipeline.run_edges` sets it from the
      configuration (:func:`epipolar_band_for`; 0 in case 2, whose views share rows).
    - ``distance_tolerance_px``: the counters of criterion 3 pool distances within this
      many pixels, because a rasterised edge and its translate differ by up to one pixel
      row by row (0 = the paper's exact distances).
    - ``min_disparity_px`` / ``max_disparity_px``: the searched disparity interval, the
      working range's (:func:`disparity_range_for`). None: 1 and the image width here, and
      :func:`psvs_sim.experiments.edges.pipeline.run_edges` sets them from its working range.
    - ``disparity_gradient_limit``: stage 2 accepts a pair whose disparity differs from
      the previous pair's by at most ``1 + distance_tolerance_px`` plus this limit times
      their distance along the edge in pixels (figural continuity). Along a plane tilted
      by theta the disparity changes by (b'/Z') tan(theta) per pixel: 0.23 for the
      PSVS's b' = 0.1 m at Z' = 0.75 m and theta = 60 deg, hence the default 0.25.
    - ``consistency_check``: the found edge, scanned back the other way, must find the
      initial edge (a left-right check; not in the paper, it turns silent wrong pairs
      into a reported ``inconsistent`` status).
    """

    selected_points: int = 5
    pairs: int = 100
    row_deviation_px: int = 2
    pixel_excess_pct: float = 25.0
    epipolar_band_px: int | None = None
    distance_tolerance_px: int = 1
    min_disparity_px: int | None = None
    max_disparity_px: int | None = None
    disparity_gradient_limit: float = 0.25
    consistency_check: bool = True

    def __post_init__(self):
        int_in_range(self.selected_points, "selected_points", *SELECTED_POINTS_RANGE)
        int_in_range(self.pairs, "pairs", *PAIRS_RANGE)
        if not _is_int(self.row_deviation_px) or self.row_deviation_px < 0:
            raise InvalidInputError(f"row_deviation_px must be an integer >= 0 (pixels), got {self.row_deviation_px!r}")
        positive(self.pixel_excess_pct, "pixel_excess_pct", strict=False)
        if self.epipolar_band_px is not None:
            int_in_range(self.epipolar_band_px, "epipolar_band_px", 0, 50)
        int_in_range(self.distance_tolerance_px, "distance_tolerance_px", 0, 10)
        if self.min_disparity_px is not None:
            int_in_range(self.min_disparity_px, "min_disparity_px", 1, 100_000)
        if self.max_disparity_px is not None:
            int_in_range(self.max_disparity_px, "max_disparity_px", self.d_min, 100_000)
        positive(self.disparity_gradient_limit, "disparity_gradient_limit", strict=False)


    @property
    def d_min(self) -> int:
        """The smallest searched disparity (None counts as 1 px)."""
        return int(self.min_disparity_px or 1)

    @property
    def band(self) -> int:
        """The epipolar band in rows either side (None counts as 0)."""
        return int(self.epipolar_band_px or 0)


def epipolar_band_for(config, z_min_m: float = 0.4) -> int:
    """Rows either side that hold the vertical disparity of eq. 16 for every point of the
    field of view at depths from ``z_min_m`` on (it shrinks with depth): 0 in case 2."""
    z = positive(z_min_m, "z_min_m")
    half_h = config.height_px / 2.0
    o1z = config.centres_m["left"][2]
    y = half_h * (z - o1z) / config.f_px  # the top and bottom rows of the left view at depth z
    vd = vertical_disparity(config, np.array([[0.0, y, z], [0.0, -y, z]]))
    return int(np.ceil(np.max(np.abs(vd)) - 1e-9))


def disparity_range_for(config, z_min_m: float, z_max_m: float) -> tuple[int, int]:
    """(min, max) disparity in whole pixels of points at depths z_min_m..z_max_m (camera
    frame): d = f b' / Z' with Z' the depth from the virtual centres, widened by 1 px."""
    lo, hi = positive(z_min_m, "z_min_m"), positive(z_max_m, "z_max_m")
    if hi <= lo:
        raise InvalidInputError(f"working range must have z_max_m > z_min_m, got {lo} and {hi}")
    o1z = config.centres_m["left"][2]
    d = lambda z: config.f_px * config.effective_baseline_m / (z - o1z)  # noqa: E731
    return max(int(np.floor(d(hi))) - 1, 1), int(np.ceil(d(lo))) + 1


def _is_int(x) -> bool:
    try:
        return not isinstance(x, bool) and float(x).is_integer()
    except (TypeError, ValueError):
        return False
