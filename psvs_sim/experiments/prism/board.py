"""The circle-grid calibration board of the look-up-table calibration (thesis Sec. 3.10.3,
Fig. 3.15): black circles on a white board, one reference circle marked by a small white
circle at its centre. Pure geometry; lengths in metres.

Board frame: origin at the reference circle's centre on the printed face, +x and +y along
the grid's columns and rows (the camera's +x right and +y down when the board faces it),
+z the face normal pointing AWAY from the printed face. Grid index (i, j): circle at
(i * spacing, j * spacing, 0), the reference at (0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.errors import ConfigError


@dataclass(frozen=True)
class CircleGridBoard:
    """``cols`` x ``rows`` circles (odd counts, the reference in the middle)."""

    cols: int = 21
    rows: int = 31
    spacing_m: float = 0.025
    diameter_m: float = 0.014
    mark_diameter_m: float = 0.006
    margin_m: float = 0.03

    def __post_init__(self):
        if self.cols < 3 or self.rows < 3 or self.cols % 2 == 0 or self.rows % 2 == 0:
            raise ConfigError(f"CircleGridBoard needs odd cols and rows >= 3, got {self.cols} x {self.rows}")
        if not 0 < self.mark_diameter_m < self.diameter_m < self.spacing_m:
            raise ConfigError("CircleGridBoard needs 0 < mark_diameter_m < diameter_m < spacing_m")

    def indices(self) -> np.ndarray:
        """(N, 2) grid indices (i, j), row-major."""
        ci, cj = self.cols // 2, self.rows // 2
        i, j = np.meshgrid(np.arange(-ci, ci + 1), np.arange(-cj, cj + 1))
        return np.column_stack([i.ravel(), j.ravel()])

    def centres(self) -> np.ndarray:
        """(N, 3) circle centres in the board frame, in the order of :meth:`indices`."""
        ij = self.indices().astype(float) * self.spacing_m
        return np.column_stack([ij, np.zeros(len(ij))])

    @property
    def size_m(self) -> tuple[float, float]:
        return ((self.cols - 1) * self.spacing_m + self.diameter_m + 2 * self.margin_m,
                (self.rows - 1) * self.spacing_m + self.diameter_m + 2 * self.margin_m)
