"""The complex image of the PSVS, eq. 1: IC = k IL + (1 - k) IR."""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import InvalidInputError


def _image(img, name: str) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype == np.uint8:
        return a.astype(np.float64)
    if a.dtype == bool or not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
        raise InvalidInputError(f"{name} must be a uint8 or real-valued image, got dtype {a.dtype}")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        raise InvalidInputError(f"{name} must be finite (it has NaN or inf pixels)")
    if a.size and (a.min() < 0.0 or a.max() > 255.0):
        raise InvalidInputError(f"{name} must lie within [0, 255], got range {a.min()} .. {a.max()}")
    return a


def blend(left, right, k: float = 0.5) -> np.ndarray:
    """Complex image IC = k IL + (1 - k) IR (eq. 1), rounded to uint8 and saturated at 255.

    ``left`` and ``right`` are images of equal shape (any shape: (H, W) gray or (H, W, 3)),
    uint8 or real-valued in [0, 255]; ``k`` in (0, 1) is the beam splitter's reflected share.
    """
    if isinstance(k, bool) or not np.isscalar(k) or not np.isfinite(k) or not 0.0 < float(k) < 1.0:
        raise InvalidInputError(f"k must be a number in the open interval (0, 1), got {k!r}")
    L, R = _image(left, "left"), _image(right, "right")
    if L.shape != R.shape:
        raise InvalidInputError(f"left and right images must have the same shape, got {L.shape} and {R.shape}")
    k = float(k)
    out = k * L + (1.0 - k) * R
    # Rounding half up, then the sensor's saturation (eq. 1 never exceeds 255 for inputs
    # within range, but a gain applied upstream may push it there).
    return np.clip(np.floor(out + 0.5), 0, 255).astype(np.uint8)
