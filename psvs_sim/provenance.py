"""The Python and library versions a run's numbers depend on (written into every run record)."""

from __future__ import annotations

import platform
from importlib.metadata import PackageNotFoundError, version

CORE = ("psvs-sim", "mujoco", "gymnasium", "numpy", "scipy", "numba", "pin", "ruckig", "opencv-python-headless")


def library_versions(extra: tuple[str, ...] = ()) -> dict:
    """``{"python": ..., dist: version or None}`` for the core libraries and ``extra`` ones."""
    out = {"python": platform.python_version()}
    for dist in CORE + tuple(extra):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = None
    return out
