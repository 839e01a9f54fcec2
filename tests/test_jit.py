"""The kernels' disk cache follows every source file of the package (numba#1833 guard)."""

import os

import numpy as np

from psvs_sim import jit


def _tree(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    return pkg


def test_source_stamp_changes_with_any_file_of_the_tree(tmp_path):
    pkg = _tree(tmp_path)
    first = jit.source_stamp(pkg)
    assert jit.source_stamp(pkg) == first  # deterministic
    b = pkg / "sub" / "b.py"
    st = b.stat()
    os.utime(b, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # an edit in a nested file
    edited = jit.source_stamp(pkg)
    assert edited != first
    b.write_text("y = 20\n")  # a change of size
    os.utime(b, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # with the same modification time
    resized = jit.source_stamp(pkg)
    assert resized != edited
    (pkg / "c.py").write_text("")  # a new file
    added = jit.source_stamp(pkg)
    assert added != resized
    (pkg / "c.py").unlink()  # and its removal
    assert jit.source_stamp(pkg) == resized
    (pkg / "notes.txt").write_text("not source")  # files other than .py do not count
    assert jit.source_stamp(pkg) == resized


def test_cache_dir_is_keyed_by_the_package_stamp(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert jit.cache_dir() == tmp_path / "numba" / jit.source_stamp()


def test_kernels_cache_in_the_stamped_directory_and_leave_numbas_setting_alone(tmp_path):
    from numba.core import config

    before = config.CACHE_DIR
    path = tmp_path / "kern.py"
    path.write_text("def twice(x):\n    return 2.0 * x / 0.0 if x == 0 else 2.0 * x\n")
    ns = {}
    exec(compile(path.read_text(), str(path), "exec"), ns)
    kernel = jit.njit(ns["twice"])
    assert kernel(3.0) == 6.0
    assert np.isnan(kernel(0.0))  # NumPy's error model: 0/0 is NaN, not ZeroDivisionError
    assert config.CACHE_DIR == before
    assert str(kernel._cache._cache_path).startswith(str(jit._CACHE_DIR))


def test_the_packages_kernels_use_the_stamped_cache():
    from psvs_sim.optics import reconstruction
    from psvs_sim.perception import correspondence, pose

    for module in (reconstruction, correspondence, pose):
        kernels = [v for v in vars(module).values() if hasattr(v, "_cache") and hasattr(v, "py_func")]
        assert kernels, f"{module.__name__} defines no compiled kernel"
        for k in kernels:
            assert str(k._cache._cache_path).startswith(str(jit._CACHE_DIR)), k


def test_a_corrupt_cache_file_is_rebuilt_and_said_once(monkeypatch, tmp_path, capsys):
    # issue 18, defect 11: with the .nbc files truncated every call failed with EOFError
    monkeypatch.setattr(jit, "_CACHE_DIR", tmp_path / "cache")
    if hasattr(jit, "RecoveringCache"):  # one line per process: as if this were the first hit
        monkeypatch.setattr(jit.RecoveringCache, "reported", False)
    path = tmp_path / "kern.py"
    path.write_text("def thrice(x):\n    return 3.0 * x\n")
    ns = {}
    exec(compile(path.read_text(), str(path), "exec"), ns)
    assert jit.njit(ns["thrice"])(2.0) == 6.0  # compiled and cached
    data = sorted((tmp_path / "cache").rglob("*.nbc"))
    assert data, "nothing was cached"
    for f in data:
        f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 2])
    capsys.readouterr()
    assert jit.njit(ns["thrice"])(2.0) == 6.0  # a fresh dispatcher reads the truncated cache
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unreadable" in err and ("EOFError" in err or "UnpicklingError" in err), err
    fresh = jit.njit(ns["thrice"])
    assert fresh(4.0) == 12.0 and capsys.readouterr().err == ""
    assert fresh.stats.cache_hits and not fresh.stats.cache_misses  # rebuilt: loaded, not compiled
