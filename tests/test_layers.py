"""The layers of the README's Architecture hold: import-linter checks the contracts written in
pyproject.toml ([tool.importlinter]) against every import of the package, function-level
ones included; and the same machinery turns red on an upward import."""

import re
import textwrap
import tomllib
from pathlib import Path

import pytest
from importlinter.cli import lint_imports

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"


def _contracts() -> list[dict]:
    return tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]


def test_every_contract_of_the_package_is_kept(capsys):
    assert lint_imports(str(PYPROJECT), no_cache=True, no_logo=True) == 0, capsys.readouterr().out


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
def test_an_upward_import_breaks_the_contract(tmp_path, monkeypatch, capsys, at_top):
    upward = "import toy.high\n" if at_top else "def f():\n    import toy.high\n"
    monkeypatch.syspath_prepend(str(tmp_path))
    config = _toy_package(tmp_path, "import toy.low\n", upward)
    assert lint_imports(str(config), no_cache=True, no_logo=True) == 1
    assert "toy.low -> toy.high" in capsys.readouterr().out


def test_a_downward_import_keeps_the_contract(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    config = _toy_package(tmp_path, "import toy.low\n", "")
    assert lint_imports(str(config), no_cache=True, no_logo=True) == 0
