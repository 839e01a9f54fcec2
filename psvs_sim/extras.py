"""The optional extras (``pyproject.toml``): the install each needs, and importing a module of
one with an error that names that install (the module is imported only where it is used)."""

from __future__ import annotations

import importlib

from psvs_sim.errors import InvalidInputError

INSTALL = {"rl": 'pip install -e ".[rl]"', "tune": 'pip install -e ".[tune]"', "scale": 'pip install -e ".[scale]"'}


def import_extra(module: str, who: str, what: str, extra: str):
    """``module``, or ``InvalidInputError("{who} needs {what}, an optional extra: pip install ...")``."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise InvalidInputError(f"{who} needs {what}, an optional extra: {INSTALL[extra]}") from None
