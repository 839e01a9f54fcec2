"""The layers of the README's Architecture hold: import-linter checks the contracts written in
pyproject.toml ([tool.importlinter]) against every import of the package, function-level
ones included; and the same machinery turns red on an upward import. No module reaches for
another's private names (a leading underscore is a module's own business)."""

import ast
import os
import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"


def _contracts() -> list[dict]:
    return tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]


def _lint(config: Path, path: Path | None = None) -> subprocess.CompletedProcess:
    """import-linter on ``config`` in a process of its own (``path`` first on its sys.path): its
    console binds to the streams it starts with, which earlier tests (Ray's) can leave closed."""
    env = dict(os.environ)
    if path is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(path), env.get("PYTHONPATH", "")])
    code = "import sys\nfrom importlinter.cli import lint_imports\n" \
           "sys.exit(lint_imports(sys.argv[1], no_cache=True, no_logo=True))"
    return subprocess.run([sys.executable, "-c", code, str(config)], capture_output=True, text=True, env=env,
                          cwd=config.parent, timeout=600)


def test_every_contract_of_the_package_is_kept():
    done = _lint(PYPROJECT)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Contracts: 6 kept, 0 broken." in done.stdout


def test_the_layers_are_the_architecture_of_the_readme():
    layers = {c["id"]: c for c in _contracts()}["layers"]
    # "a | b", "a : b": siblings of one layer; "(a)": a layer that may be absent
    names = [n.strip(" ()") for layer in layers["layers"] for n in re.split(r"[|:]", layer)]
    # lowest last: the one-way chain of the README, the experiments above the core, the CLI on top
    order = ["cli", "benchmarks", "experiments", "tuning", "evaluation", "training", "remote", "envs", "teach", "sim",
             "scenario", "calibration", "control", "perception", "sensor", "optics"]
    assert [n for n in names if n in order] == order
    assert layers["exhaustive"] is True
    packages = {p.name for p in (ROOT / "psvs_sim").iterdir() if (p / "__init__.py").is_file()}
    assert packages <= set(names)


def _toy_package(tmp_path: Path, high_imports: str, low_imports: str) -> Path:
    """A package ``toy`` with a ``high`` and a ``low`` module and a layers contract (high
    above low) written the way pyproject.toml writes them."""
    pkg = tmp_path / "toy"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "high.py").write_text(high_imports)
    (pkg / "low.py").write_text(low_imports)
    config = tmp_path / "contracts.toml"
    config.write_text(textwrap.dedent("""
        [tool.importlinter]
        root_package = "toy"

        [[tool.importlinter.contracts]]
        id = "layers"
        name = "high above low"
        type = "layers"
        containers = ["toy"]
        layers = ["high", "low"]
    """))
    return config


@pytest.mark.parametrize("at_top", [True, False])
def test_an_upward_import_breaks_the_contract(tmp_path, at_top):
    upward = "import toy.high\n" if at_top else "def f():\n    import toy.high\n"
    config = _toy_package(tmp_path, "import toy.low\n", upward)
    done = _lint(config, tmp_path)
    assert done.returncode == 1 and "toy.low -> toy.high" in done.stdout, done.stdout + done.stderr


def test_a_downward_import_keeps_the_contract(tmp_path):
    config = _toy_package(tmp_path, "import toy.low\n", "")
    done = _lint(config, tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr


def private_names_used_across_modules(package: Path) -> list[tuple[str, int, str]]:
    """(file, line, use) of every ``from psvs_sim... import _name`` and every ``name._attr``
    where ``name`` was imported from the package (a module, class or function of another
    module)."""
    found = []
    for path in sorted(package.rglob("*.py")):
        tree = ast.parse(path.read_text())
        imported = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(package.name):
                for alias in node.names:
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        found.append((path.name, node.lineno, f"from {node.module} import {alias.name}"))
                    imported.add(alias.asname or alias.name)
            elif isinstance(node, ast.Import):
                imported.update(a.asname or a.name.split(".")[0] for a in node.names if a.name.startswith(package.name))
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in imported):
                found.append((path.name, node.lineno, f"{node.value.id}.{node.attr}"))
    return found


def test_no_module_uses_another_modules_private_names(tmp_path):
    assert private_names_used_across_modules(ROOT / "psvs_sim") == []
    toy = tmp_path / "psvs_sim"
    toy.mkdir()
    (toy / "low.py").write_text("def _helper():\n    return 1\n")
    (toy / "high.py").write_text("from psvs_sim import low\nfrom psvs_sim.low import _helper\n\n"
                                 "def f():\n    return low._helper() + _helper()\n")
    assert [use for _, _, use in private_names_used_across_modules(toy)] == [
        "from psvs_sim.low import _helper", "low._helper"]
