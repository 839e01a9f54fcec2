"""Search spaces: which parameters of a controller ``tune`` varies, over what.

A space file (schema ``psvs_sim.tune_space`` v1, read strictly)::

    {"schema": "psvs_sim.tune_space", "schema_version": 1,
     "units": {"low": "the parameter's unit", "high": "the parameter's unit"},
     "parameters": {
       "gain": {"type": "float", "low": 0.25, "high": 4.0, "log": true},
       "interaction": {"type": "choice", "choices": ["current", "desired", "mean"]}}}

``type``: ``float`` or ``int`` (with ``low`` < ``high`` and ``log``; a log range needs
``low`` > 0) or ``choice`` (a non-empty list of distinct ``choices``). Every name must be a
parameter of the controller (:func:`psvs_sim.evaluation.controllers.controller_parameters`:
PBVS's ``gain``, the adaptive gain's three, IBVS's ``gain`` and ``interaction``, the keyword
parameters of a user's controller class), and each range must fit it (a positive parameter
cannot range to 0, a choice only among its choices).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from psvs_sim.errors import ConfigError
from psvs_sim.fileio import read_json_document, require

SCHEMA, SCHEMA_VERSION = "psvs_sim.tune_space", 1
TYPES = ("float", "int", "choice")
_NUMERIC = {"positive", "nonnegative", "real", "integer"}


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: ``kind`` ``float`` | ``int`` (``low``, ``high``, ``log``) or
    ``choice`` (``choices``)."""

    name: str
    kind: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple = ()

    def to_dict(self) -> dict:
        if self.kind == "choice":
            return {"type": "choice", "choices": list(self.choices)}
        return {"type": self.kind, "low": self.low, "high": self.high, "log": self.log}

    def holds(self, value) -> bool:
        """Whether ``value`` lies in this dimension."""
        if self.kind == "choice":
            return any(value == c and isinstance(value, bool) == isinstance(c, bool) for c in self.choices)
        return _number(value) and self.low <= value <= self.high and (self.kind != "int" or float(value).is_integer())

    def distribution(self):
        """The Optuna distribution of this dimension."""
        import optuna  # optional extra (tune): imported only when used

        if self.kind == "choice":
            return optuna.distributions.CategoricalDistribution(list(self.choices))
        if self.kind == "int":
            return optuna.distributions.IntDistribution(int(self.low), int(self.high), log=self.log)
        return optuna.distributions.FloatDistribution(self.low, self.high, log=self.log)


def load_space(path, parameters: dict) -> tuple[Dimension, ...]:
    """Read a space file and check it against ``parameters`` (name -> ``Parameter`` of the
    controller); an error names the file and the parameter."""
    doc = read_json_document(path, SCHEMA, (SCHEMA_VERSION,))
    extra = sorted(set(doc) - {"schema", "schema_version", "units", "parameters"})
    if extra:
        raise ConfigError(f"{path}: unknown field {extra[0]!r}")
    params = require(doc, "parameters", str(path))
    if not isinstance(params, dict) or not params:
        raise ConfigError(f"{path}: 'parameters' must be a non-empty object of parameter ranges")
    return tuple(parse_dimension(name, d, parameters, f"{path}: parameters.{name}") for name, d in params.items())


def parse_dimension(name: str, d, parameters: dict, where: str) -> Dimension:
    if name not in parameters:
        known = sorted(parameters) or "none"
        raise ConfigError(f"{where}: the controller has no parameter {name!r} (its parameters: {known})")
    param = parameters[name]
    if not isinstance(d, dict) or d.get("type") not in TYPES:
        raise ConfigError(f"{where}.type must be one of {list(TYPES)}")
    kind = d["type"]
    fields = ("type", "choices") if kind == "choice" else ("type", "low", "high", "log")
    if set(d) != set(fields):
        raise ConfigError(f"{where} must hold exactly {list(fields)}, got {sorted(d)}")
    if kind == "choice":
        choices = d["choices"]
        if not isinstance(choices, list) or not choices or len(set(map(repr, choices))) != len(choices):
            raise ConfigError(f"{where}.choices must be a non-empty list of distinct values, got {choices!r}")
        allowed = param.choices if param.kind == "choice" else (True, False) if param.kind == "bool" else None
        if allowed is None:
            if param.kind not in _NUMERIC or not all(_number(c) for c in choices):
                raise ConfigError(f"{where}.choices: {name} takes numbers")
        elif any(c not in allowed or (param.kind == "bool") != isinstance(c, bool) for c in choices):
            raise ConfigError(f"{where}.choices must be among {list(allowed)}, got {choices!r}")
        return Dimension(name, "choice", choices=tuple(choices))
    if param.kind not in _NUMERIC:
        raise ConfigError(f"{where}: {name} is a {param.kind} parameter: give it a 'choice' range")
    if param.kind == "integer" and kind != "int":
        raise ConfigError(f"{where}: {name} takes integers: give it an 'int' range")
    low, high, log = d["low"], d["high"], d["log"]
    if not (_number(low) and _number(high)) or (kind == "int" and not (isinstance(low, int) and isinstance(high, int))):
        raise ConfigError(f"{where}: low and high must be {'integers' if kind == 'int' else 'finite numbers'}")
    if not low < high:
        raise ConfigError(f"{where}: the range is empty (low {low} must be below high {high})")
    if not isinstance(log, bool):
        raise ConfigError(f"{where}.log must be true or false")
    if log and low <= 0:
        raise ConfigError(f"{where}: a log range needs low > 0, got {low}")
    if (param.kind == "positive" and low <= 0) or (param.kind == "nonnegative" and low < 0):
        raise ConfigError(f"{where}: {name} must be {'> 0' if param.kind == 'positive' else '>= 0'}, the range "
                          f"starts at {low}")
    return Dimension(name, kind, low, high, log)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def space_record(dims: tuple[Dimension, ...]) -> dict:
    """The space as plain JSON values (the study's identity holds it)."""
    return {d.name: d.to_dict() for d in dims}
