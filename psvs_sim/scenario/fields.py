"""Strict reading of the JSON records of a scenario: every field present, none unknown, each
of its type, with errors that name the field by its path (``scenario.timing.latency_s``)."""

from __future__ import annotations

import math

from psvs_sim.errors import ConfigError


def record(value, where: str, names: tuple[str, ...]) -> dict:
    """``value`` as a mapping holding exactly the keys ``names``."""
    if not isinstance(value, dict):
        raise ConfigError(f"{where} must be a JSON object, got {type(value).__name__}")
    missing = [n for n in names if n not in value]
    if missing:
        raise ConfigError(f"{where} is missing the field(s) {missing}")
    unknown = sorted(set(value) - set(names))
    if unknown:
        raise ConfigError(f"{where} has unknown field(s) {unknown}; its fields are {list(names)}")
    return value


def number(value, where: str, lo: float | None = None, hi: float | None = None, strict_lo: bool = False) -> float:
    """A finite real number (not a bool) within the given bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number, got {value!r}")
    x = float(value)
    if lo is not None and (x < lo or (strict_lo and x == lo)):
        raise ConfigError(f"{where} must be {'>' if strict_lo else '>='} {lo}, got {x}")
    if hi is not None and x > hi:
        raise ConfigError(f"{where} must be <= {hi}, got {x}")
    return x


def integer(value, where: str, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{where} must be an integer, got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f"{where} must lie in [{lo}, {hi}], got {value}")
    return int(value)


def vector(value, where: str, length: int, lo: float | None = None) -> tuple[float, ...]:
    """A list of ``length`` finite numbers."""
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ConfigError(f"{where} must be a list of {length} numbers, got {value!r}")
    return tuple(number(v, f"{where}[{i}]", lo) for i, v in enumerate(value))


def text(value, where: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{where} must be a string, got {value!r}")
    return value


def choice(value, where: str, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ConfigError(f"{where} must be one of {list(allowed)}, got {value!r}")
    return value


def boolean(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{where} must be true or false, got {value!r}")
    return value


def kind_record(value, where: str, kinds: dict[str, tuple[str, ...]]) -> dict:
    """A record with a ``kind`` field whose other fields are those of its kind."""
    if not isinstance(value, dict):
        raise ConfigError(f"{where} must be a JSON object, got {type(value).__name__}")
    kind = choice(value.get("kind"), f"{where}.kind", tuple(kinds))
    return record(value, f"{where} (kind {kind!r})", ("kind",) + kinds[kind])


def merge(base: dict, changes: dict, where: str) -> dict:
    """``base`` with ``changes`` laid over it, nested records merged key by key; a record
    with a ``kind`` that changes is replaced whole (its fields are the new kind's)."""
    out = dict(base)
    for key, value in changes.items():
        if key not in base:
            raise ConfigError(f"{where} has no field {key!r}; its fields are {list(base)}")
        old = base[key]
        if isinstance(old, dict) and isinstance(value, dict) and value.get("kind", old.get("kind")) == old.get("kind"):
            out[key] = merge(old, value, f"{where}.{key}")
        else:
            out[key] = value
    return out
