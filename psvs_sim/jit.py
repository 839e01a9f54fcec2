"""How psvs_sim compiles its per-frame kernels (Numba, nopython mode).

Perception from LED centroids works on a handful of points per frame, where NumPy's cost
per call (about a microsecond) and not the arithmetic sets the time; the hot-path kernels
are therefore written as loops and compiled with :func:`njit`. One set of options for all:

* ``error_model="numpy"``: a division by zero gives inf/NaN as in NumPy, not an exception,
  so a kernel means what the array code it replaces meant.
* no ``fastmath``: results are bitwise reproducible (the environments promise that).
* ``nogil``: kernels release the GIL (vector-env threads, users' thread pools).
* a disk cache, so only the first process after an install or an edit of a kernel pays the
  compile time (spawned vector-env workers load it). Numba's own cache checks only the stamp
  of the file that defines a kernel, not of the files whose kernels it calls and inlines
  (numba#1833): editing ``optics/reconstruction.py`` would leave the perception kernels
  built on it running the old code, silently. So the cache lives in a directory named after
  the contents of every module that defines a kernel (:data:`KERNEL_MODULES`, with this
  one, whose options they are compiled with), :func:`cache_dir`: an edit of any of them
  starts a fresh cache, an edit anywhere else (the CLI, the environments) costs no
  recompile, and neither does a touch or a fresh checkout of unchanged files (the cache
  files of these modules' kernels carry the same content digest instead of Numba's
  modification time). A kernel
  only calls kernels and reads constants of these modules (``tests/test_jit.py`` checks
  the list against the source). Kernels compile lazily, on their first call, so a path
  compiles only the kernels it runs. A cache file that cannot be read (truncated by a
  full disk or a killed process, garbled) counts as a miss: that kernel's files are
  removed, it is compiled and cached again, and one line on stderr says so
  (:class:`RecoveringCache`); Numba alone would fail on every call until the folder was
  deleted by hand.

``NUMBA_DISABLE_JIT=1`` runs the same kernels as plain Python (slow; for debugging).
"""

from __future__ import annotations

import glob
import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba.core import config as _numba_config
from numba.core.caching import FunctionCache

_PACKAGE = Path(__file__).resolve().parent
#: Stale cache directories (other source stamps) older than this are removed.
_STALE_AFTER_S = 24 * 3600.0


#: The modules (relative to the package) that define compiled kernels: what the kernels'
#: machine code depends on.
KERNEL_MODULES = (
    "jit.py",
    "linalg.py",
    "optics/lens.py",
    "optics/projection.py",
    "optics/reconstruction.py",
    "perception/correspondence.py",
    "perception/pipeline.py",
    "perception/pose.py",
    "perception/stereo.py",
    "control/dls.py",
    "control/limits.py",
    "robot/ik.py",
    "sensor/dark_scene.py",
    "sensor/scene_geoms.py",
    "sim/loop.py",
    "teach/smoothing.py",
)


def source_stamp(package: Path = _PACKAGE, modules=KERNEL_MODULES) -> str:
    """A digest of the path and contents of each of ``modules`` under ``package``."""
    h = hashlib.blake2b(digest_size=8)
    for name in sorted(modules):
        path = package / name
        h.update(f"{name}\0".encode())
        h.update(path.read_bytes() if path.exists() else b"\0missing")
        h.update(b"\n")
    return h.hexdigest()


def cache_dir() -> Path:
    """Where the kernels are cached: ``$NUMBA_CACHE_DIR`` (or ``$XDG_CACHE_HOME``, default
    ``~/.cache``) ``/psvs_sim/numba/<source stamp>``."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "psvs_sim")
    return Path(base) / "numba" / _STAMP


def _prune_stale(current: Path) -> None:
    """Remove the caches of other kernel sources that nobody has written to for a day."""
    now = time.time()
    for other in current.parent.glob("*"):
        try:
            if other != current and other.is_dir() and now - other.stat().st_mtime > _STALE_AFTER_S:
                shutil.rmtree(other, ignore_errors=True)
        except OSError:
            pass


class _FirstCompileNotice(numba.core.event.Listener):
    """One line on stderr when the first kernel of a fresh cache starts compiling (the first
    process after an install or an edit of a kernel module waits for all it calls), then
    unregisters itself."""

    def on_start(self, event) -> None:
        dispatcher = event.data.get("dispatcher")
        code = getattr(getattr(dispatcher, "py_func", None), "__code__", None)
        if code is not None and Path(code.co_filename).resolve() in _KERNEL_PATHS:
            numba.core.event.unregister("numba:compile", self)
            print(f"psvs_sim: compiling the per-frame kernels, once after an install or an edit of them (later "
                  f"processes load them from {_CACHE_DIR}; `psvs-sim compile` does it ahead)", file=sys.stderr, flush=True)

    def on_end(self, event) -> None:
        pass


_STAMP = source_stamp()
_KERNEL_PATHS = {(_PACKAGE / name).resolve() for name in KERNEL_MODULES}
_CACHE_DIR = cache_dir()
if not _CACHE_DIR.exists():
    _prune_stale(_CACHE_DIR)
    numba.core.event.register("numba:compile", _FirstCompileNotice())


class RecoveringCache(FunctionCache):
    """Numba's disk cache of one kernel, reading an unreadable file as a miss (module docstring)."""

    reported = False  # one line per process, however many kernels were hit

    def __init__(self, py_func):
        super().__init__(py_func)
        if Path(py_func.__code__.co_filename).resolve() in _KERNEL_PATHS:
            # The directory already names this file's contents; Numba's stamp (its modification
            # time) would only add recompiles after a touch or a checkout. A kernel defined
            # elsewhere (a user's, a test's) keeps Numba's stamp for its own file.
            self._cache_file._source_stamp = _STAMP

    def load_overload(self, sig, target_context):
        try:
            return super().load_overload(sig, target_context)
        except Exception as exc:  # pickle's EOFError/UnpicklingError, or whatever garbled bytes decode to
            index = Path(self._cache_file._index_path)
            for path in [index, *map(Path, glob.glob(glob.escape(str(index)[:-len(".nbi")]) + ".*.nbc"))]:
                path.unlink(missing_ok=True)
            if not RecoveringCache.reported:
                RecoveringCache.reported = True
                print(f"psvs_sim: the compiled-kernel cache in {index.parent} was unreadable "
                      f"({type(exc).__name__}); compiling the kernels again (about 15 s) and caching them anew",
                      file=sys.stderr)
            return None


def njit(func):
    """Compile ``func`` with psvs_sim's options (module docstring), cached in :func:`cache_dir`."""
    dispatcher = numba.njit(nogil=True, error_model="numpy")(func)
    if not isinstance(dispatcher, numba.core.registry.CPUDispatcher):
        return dispatcher  # NUMBA_DISABLE_JIT=1: the plain Python function
    # Numba picks a cache's directory from its config when the cache is made: point it at
    # ours for this kernel only, so that the user's own cached Numba functions are unaffected.
    previous = _numba_config.CACHE_DIR
    _numba_config.CACHE_DIR = str(_CACHE_DIR)
    try:
        dispatcher._cache = RecoveringCache(dispatcher.py_func)  # what enable_caching() does, with recovery
    finally:
        _numba_config.CACHE_DIR = previous
    return dispatcher


def kernel_input(a, dtype=np.float64) -> np.ndarray:
    """``a`` as a C-contiguous, writable array of ``dtype`` (a copy only when it is not one):
    what the compiled kernels of psvs_sim take, so that each compiles once (Numba types
    read-only and strided arrays apart)."""
    a = np.asarray(a, dtype=dtype)
    return a if a.flags.c_contiguous and a.flags.writeable else np.array(a, order="C")
