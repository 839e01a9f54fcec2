"""Scenarios: one validated description of a run behind every environment and command.

``load_scenario(ref)`` takes a :class:`Scenario`, the name of a bundled scenario
(:data:`BUNDLED`) or the path of a scenario file, and returns the scenario, with keyword
overrides of its fields laid over it (:meth:`Scenario.replace`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from psvs_sim.errors import ConfigError
from psvs_sim.scenario.model import (
    Belief, Disturbances, Occlusion, Scenario, SensorSpec, Start, TargetMotion,
)
from psvs_sim.scenario.timing import Timing

DEFAULT = "paradigm1"


def bundled_names() -> list[str]:
    """The names of the scenarios shipped with the package."""
    root = resources.files("psvs_sim.scenario") / "bundled"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".json"))


def load_scenario(ref=None, **overrides) -> Scenario:
    """A scenario from a :class:`Scenario`, a bundled name or a file path (default: paradigm 1),
    with ``overrides`` of its fields."""
    if ref is None:
        ref = DEFAULT
    if isinstance(ref, Scenario):
        scenario = ref
    elif isinstance(ref, (str, Path)):
        name = str(ref)
        if name in bundled_names():
            with resources.as_file(resources.files("psvs_sim.scenario") / "bundled" / f"{name}.json") as path:
                scenario = Scenario.load(path)
        elif Path(name).is_file():
            scenario = Scenario.load(name)
        else:
            raise ConfigError(f"scenario {name!r} is neither a bundled scenario ({', '.join(bundled_names())}) "
                              "nor an existing file")
    else:
        raise ConfigError(f"scenario must be a Scenario, a bundled name or a file path, got {type(ref).__name__}")
    return scenario.replace(**overrides) if overrides else scenario


__all__ = ["Scenario", "Start", "SensorSpec", "Occlusion", "TargetMotion", "Disturbances", "Belief", "Timing",
           "load_scenario", "bundled_names", "DEFAULT"]
