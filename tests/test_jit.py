"""The kernels' disk cache follows the contents of the kernel modules (numba#1833 guard)."""

import ast
import importlib
import inspect
import os
import types

from pathlib import Path

import numpy as np

from psvs_sim import jit

PACKAGE = Path(jit.__file__).resolve().parent


def _tree(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "kern.py").write_text("x = 1\n")
    (pkg / "sub" / "inlined.py").write_text("y = 2\n")
    (pkg / "cli.py").write_text("z = 3\n")
    return pkg


def test_source_stamp_follows_the_kernel_modules_contents_only(tmp_path):
    pkg = _tree(tmp_path)
    modules = ("kern.py", "sub/inlined.py")
    first = jit.source_stamp(pkg, modules)
    assert jit.source_stamp(pkg, modules) == first  # deterministic
    inlined = pkg / "sub" / "inlined.py"
    st = inlined.stat()
    os.utime(inlined, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # a touch (checkout, copy): no change
    assert jit.source_stamp(pkg, modules) == first
    inlined.write_text("y = 3\n")  # an edit of a kernel module, same size
    edited = jit.source_stamp(pkg, modules)
    assert edited != first
    (pkg / "cli.py").write_text("z = 30  # edited\n")  # an edit outside the kernels: no recompile
    (pkg / "new.py").write_text("")
    assert jit.source_stamp(pkg, modules) == edited
    inlined.unlink()  # a kernel module removed
    assert jit.source_stamp(pkg, modules) != edited


def test_cache_dir_is_keyed_by_the_kernel_stamp(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert jit.cache_dir() == tmp_path / "numba" / jit.source_stamp()


def _kernel_modules():
    """Modules of the package that compile kernels with psvs_sim.jit (read from the source)."""
    found = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "psvs_sim.jit" and any(a.name == "njit" for a in node.names):
                found.add(path.relative_to(PACKAGE).as_posix())
    return found


def test_the_listed_kernel_modules_are_the_ones_that_define_kernels():
    assert _kernel_modules() | {"jit.py"} == set(jit.KERNEL_MODULES)


def test_kernels_use_only_kernels_and_constants_of_the_listed_modules():
    """What Numba freezes into a kernel (the callees it inlines, the global constants it
    reads) must come from a listed module, or an edit elsewhere would go unseen."""
    listed = {"psvs_sim." + m[:-3].replace("/", ".") for m in jit.KERNEL_MODULES}
    for name in sorted(listed - {"psvs_sim.jit"}):
        module = importlib.import_module(name)
        source = ast.parse(inspect.getsource(module))
        own = {t.id for node in source.body if isinstance(node, (ast.Assign, ast.AnnAssign))
               for target in (node.targets if isinstance(node, ast.Assign) else [node.target])
               for t in ast.walk(target) if isinstance(t, ast.Name)}
        imported_from = {a.asname or a.name: node.module for node in source.body if isinstance(node, ast.ImportFrom)
                         for a in node.names}
        for kname, kernel in vars(module).items():
            if not (hasattr(kernel, "py_func") and kernel.py_func.__module__ == name):
                continue
            for ref in kernel.py_func.__code__.co_names:
                if ref not in kernel.py_func.__globals__:
                    continue  # an attribute name (np.empty's "empty"), not a global
                value = kernel.py_func.__globals__[ref]
                where = f"{name}.{kname} uses {ref}"
                if isinstance(value, types.ModuleType):
                    assert not value.__name__.startswith("psvs_sim") or value.__name__ in listed, where
                elif hasattr(value, "py_func"):
                    assert value.py_func.__module__ in listed, where
                elif ref in imported_from:
                    assert imported_from[ref] in listed or not imported_from[ref].startswith("psvs_sim"), where
                else:
                    assert ref in own or isinstance(value, type) or callable(value), where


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


def test_package_kernels_carry_the_content_stamp_and_others_numbas_own(tmp_path):
    from psvs_sim.optics import reconstruction

    assert reconstruction.pair_point._cache._cache_file._source_stamp == jit._STAMP
    path = tmp_path / "user.py"
    path.write_text("def half(x):\n    return 0.5 * x\n")
    ns = {}
    exec(compile(path.read_text(), str(path), "exec"), ns)
    kernel = jit.njit(ns["half"])
    assert kernel._cache._cache_file._source_stamp != jit._STAMP  # Numba's: its own edits recompile it


def _run_a_kernel(cache: Path) -> str:
    """stderr of a fresh process that calls one of the package's kernels with ``cache`` as its cache."""
    import subprocess
    import sys

    code = "import numpy as np\nfrom psvs_sim.linalg import argmin\nassert argmin(np.array([3.0, 1.0, 2.0])) == 1\n"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(cache)})
    assert done.returncode == 0, done.stderr
    return done.stderr


def test_the_first_compile_of_a_fresh_cache_is_said_once(tmp_path):
    first = _run_a_kernel(tmp_path)
    assert first.count("psvs_sim: compiling the per-frame kernels") == 1 and str(jit.cache_dir().name) in first
    assert "compiling" not in _run_a_kernel(tmp_path)  # the next process loads them: nothing to say
