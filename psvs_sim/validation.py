"""Checks of user input that fail early with a message naming the argument and the problem."""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import InvalidInputError


def finite_array(value, name: str, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float64 array, checking its shape (None = any length) and finiteness."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: an integer beyond any float
        raise InvalidInputError(f"{name} must be numeric, got {type(value).__name__}: {exc}") from None
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
        if not ok:
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
            raise InvalidInputError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidInputError(f"{name} has a non-finite entry (NaN or inf) at index {tuple(int(i) for i in bad)}")
    return arr


def finite_vector(value, name: str, length: int | None = None) -> np.ndarray:
    """A 1-D finite float vector of the given length."""
    return finite_array(value, name, (length,))


def pose_matrix(value, name: str, tol: float = 1e-6) -> np.ndarray:
    """A 4x4 homogeneous transform with an orthonormal, right-handed rotation."""
    T = finite_array(value, name, (4, 4))
    _check_poses(T[None], tol, lambda i: name)
    return T


def pose_matrices(value, name: str, tol: float = 1e-6) -> np.ndarray:
    """(N, 4, 4) transforms, each checked as :func:`pose_matrix` checks one; the error names
    the first bad one."""
    T = finite_array(value, name, (None, 4, 4))
    _check_poses(T, tol, lambda i: f"{name}[{i}]")
    return T


def _check_poses(T: np.ndarray, tol: float, where) -> None:
    bottom = np.all(np.isclose(T[:, 3], [0.0, 0.0, 0.0, 1.0], atol=tol), axis=1)
    if not bottom.all():
        i = int(np.argmin(bottom))
        raise InvalidInputError(f"{where(i)} must have last row [0, 0, 0, 1], got {T[i, 3].tolist()}")
    R = T[:, :3, :3]
    proper = np.all(np.isclose(np.swapaxes(R, 1, 2) @ R, np.eye(3), atol=tol), axis=(1, 2)) & (np.linalg.det(R) >= 0)
    if not proper.all():
        raise InvalidInputError(f"{where(int(np.argmin(proper)))} rotation block is not a proper rotation matrix")


def positive(value, name: str, strict: bool = True) -> float:
    """A finite scalar > 0 (or >= 0 when ``strict`` is False)."""
    x = float(finite_array(value, name, ()))
    if (strict and x <= 0) or (not strict and x < 0):
        raise InvalidInputError(f"{name} must be {'>' if strict else '>='} 0, got {x}")
    return x


def in_range(value, name: str, lo: float, hi: float) -> float:
    """A finite scalar in the closed interval [lo, hi]."""
    x = float(finite_array(value, name, ()))
    if not lo <= x <= hi:
        raise InvalidInputError(f"{name} must lie in [{lo}, {hi}], got {x}")
    return x


def int_in_range(value, name: str, lo: int, hi: int) -> int:
    """An integer in the closed interval [lo, hi] (rejects bools and floats with a fraction)."""
    try:
        integral = not isinstance(value, bool) and float(value).is_integer()
    except (TypeError, ValueError, OverflowError):
        integral = False
    if not integral:
        raise InvalidInputError(f"{name} must be an integer, got {value!r}")
    x = int(value)
    if not lo <= x <= hi:
        raise InvalidInputError(f"{name} must lie in [{lo}, {hi}], got {x}")
    return x
