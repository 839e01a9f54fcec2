"""How psvs_sim compiles its per-frame kernels (Numba, nopython mode).

Perception from LED centroids works on a handful of points per frame, where NumPy's cost
per call (about a microsecond) and not the arithmetic sets the time; the hot-path kernels
are therefore written as loops and compiled with :func:`njit`. One set of options for all:

* ``cache=True``: compiled code is kept on disk (beside the sources, or in the user's cache
  directory when those are read-only), so only the first process after an install or an
  edit pays the compile time; spawned vector-env workers load it.
* ``error_model="numpy"``: a division by zero gives inf/NaN as in NumPy, not an exception,
  so a kernel means what the array code it replaces meant.
* no ``fastmath``: results are bitwise reproducible (the environments promise that).
"""

from __future__ import annotations

import functools

import numba

njit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")
