"""Edge width of an image profile: the distance (px) over which it rises from 10 % to 90 %
of the step between its dark and bright plateaus (the thesis' dispersion argument, Sec. 3.10)."""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import InvalidInputError


def _crossing(p: np.ndarray, level: float) -> float:
    i = int(np.argmax(p >= level))
    if i == 0:
        return 0.0
    return (i - 1) + (level - p[i - 1]) / (p[i] - p[i - 1])


def edge_width_px(profile, lo: float = 0.1, hi: float = 0.9, plateau: int = 4) -> float:
    """10-90 % width of one dark-to-bright step in ``profile`` (either direction); the plateaus
    are the means of ``plateau`` samples at each end."""
    p = np.asarray(profile, dtype=float).ravel()
    if p.size < 2 * plateau + 2 or not np.all(np.isfinite(p)):
        raise InvalidInputError(f"profile must be finite with at least {2 * plateau + 2} samples")
    a, b = p[:plateau].mean(), p[-plateau:].mean()
    if abs(b - a) < 1e-6:
        raise InvalidInputError("profile has no step (its two ends are equally bright)")
    q = (p - a) / (b - a)  # 0 -> 1 whichever way the step goes
    q = np.maximum.accumulate(q)  # monotone envelope: noise cannot create a second crossing
    return float(_crossing(q, hi) - _crossing(q, lo))
