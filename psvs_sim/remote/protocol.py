"""The ``psvs_sim.remote`` v1 wire format: newline-delimited JSON objects, read strictly.

Pure functions (no sockets): encoding a message, decoding one line, and the field checks
whose errors name the field (``action[2]``), so that a client written in any language gets
told what was wrong. The protocol itself is documented in ``docs/remote-protocol.md``.
"""

from __future__ import annotations

import json
import math

PROTOCOL = "psvs_sim.remote"
VERSION = 1
#: Longest line either side accepts, in bytes without its newline (a hello with scenario
#: overrides is a few kB; an observation without its image under 4 kB).
MAX_LINE_BYTES = 65536
#: Error codes of an ``error`` reply.
ERROR_CODES = ("bad_json", "line_too_long", "bad_field", "unknown_type", "out_of_order", "bad_scenario", "busy",
               "unauthorized", "internal_error")
CLIENT_TYPES = ("hello", "reset", "act", "close")


class ProtocolError(Exception):
    """A message the server refuses: ``code`` (:data:`ERROR_CODES`), the ``field`` it names
    (a JSON path such as ``action[2]``, or None for the line as a whole) and a message."""

    def __init__(self, code: str, message: str, field: str | None = None):
        super().__init__(message)
        self.code, self.field = code, field

    def reply(self) -> dict:
        return {"type": "error", "code": self.code, "field": self.field, "message": str(self)}


def _refuse_constant(name: str):
    # NaN, Infinity and -Infinity are not JSON (RFC 8259), though Python's parser takes them
    raise ValueError(f"{name} is not a JSON number")


def _no_duplicates(pairs):
    obj = {}
    for key, value in pairs:
        if key in obj:
            raise ValueError(f"key {key!r} appears twice")
        obj[key] = value
    return obj


def decode(line: bytes) -> dict:
    """One line (without its newline) -> a message object with a string ``type``."""
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError("bad_json", f"the line is not UTF-8 (byte {exc.start})") from None
    try:
        msg = json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=_no_duplicates)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError("bad_json", f"the line is not one JSON object: {exc}") from None
    if not isinstance(msg, dict):
        raise ProtocolError("bad_json", f"a message must be a JSON object, got a {type(msg).__name__}")
    kind = msg.get("type")
    if kind is None:
        raise ProtocolError("bad_field", "a message needs a 'type'", "type")
    if not isinstance(kind, str):
        raise ProtocolError("bad_field", "'type' must be a string", "type")
    return msg


def _json_safe(value):
    """NaN/inf -> null (JSON has no such numbers), numpy scalars and arrays -> plain values."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if hasattr(value, "tolist"):
        return _json_safe(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def encode(msg: dict) -> bytes:
    """A message as one line, newline included (floats in their shortest round-trip form)."""
    return json.dumps(_json_safe(msg), allow_nan=False, separators=(",", ":")).encode() + b"\n"


# ---------------------------------------------------------------------- field checks
def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def known_fields(msg: dict, allowed: tuple[str, ...]) -> None:
    unknown = sorted(set(msg) - set(allowed) - {"type"})
    if unknown:
        raise ProtocolError("bad_field", f"{msg['type']}: unknown field {unknown[0]!r}; known: {list(allowed)}",
                            unknown[0])


def require(msg: dict, key: str):
    if key not in msg:
        raise ProtocolError("bad_field", f"{msg['type']}: missing field {key!r}", key)
    return msg[key]


def number_list(value, name: str, length: int) -> list[float]:
    """``length`` finite numbers (floats)."""
    if not isinstance(value, list):
        raise ProtocolError("bad_field", f"{name} must be a list of {length} numbers", name)
    if len(value) != length:
        raise ProtocolError("bad_field", f"{name} must have {length} numbers, got {len(value)}", name)
    out = []
    for i, v in enumerate(value):
        if not _is_number(v):
            raise ProtocolError("bad_field", f"{name}[{i}] must be a number, got {type(v).__name__}", f"{name}[{i}]")
        try:
            x = float(v)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            raise ProtocolError("bad_field", f"{name}[{i}] must be a finite number", f"{name}[{i}]")
        out.append(x)
    return out


def integer(value, name: str, lo: int, hi: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ProtocolError("bad_field", f"{name} must be an integer, got {type(value).__name__}", name)
    if not lo <= value <= hi:
        raise ProtocolError("bad_field", f"{name} must be in [{lo}, {hi}], got {value}", name)
    return value


def choice(value, name: str, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ProtocolError("bad_field", f"{name} must be one of {list(allowed)}, got {value!r}", name)
    return value


def boolean(value, name: str) -> bool:
    if not isinstance(value, bool):
        raise ProtocolError("bad_field", f"{name} must be true or false, got {type(value).__name__}", name)
    return value


def string(value, name: str, max_len: int = 1024) -> str:
    if not isinstance(value, str) or len(value) > max_len:
        raise ProtocolError("bad_field", f"{name} must be a string of at most {max_len} characters", name)
    return value


def obj(value, name: str) -> dict:
    if not isinstance(value, dict):
        raise ProtocolError("bad_field", f"{name} must be a JSON object, got {type(value).__name__}", name)
    return value
