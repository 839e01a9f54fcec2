"""The taught-path file: an open JSON format, written atomically, validated field by field on load.

Schema ``psvs_sim.taught_path``, version 1::

    {
      "schema": "psvs_sim.taught_path",
      "schema_version": 1,
      "units": {"length": "mm", "angle": "deg", "time": "s"},
      "frame": "robot_base",            # poses are T_base_tob, the paper's state vector
      "record_cycle_s": 0.07,           # nominal spacing: the median step of t_s, within 25 %
      "samples": [                      # >= 2, t_s strictly increasing
        {"t_s": 0.0, "x_mm": ..., "y_mm": ..., "z_mm": ..., "thx_deg": ..., "thy_deg": ..., "thz_deg": ...},
        ...
      ],
      "provenance": {...},              # free-form: configuration, seed, robot, psvs config, ...
      "truth": [ {same keys}, ... ]     # optional: the TOB's true pose at each sample (simulation only)
    }

Angles follow the paper's state vector: ``R = Rz(thz) Ry(thy) Rx(thx)``
(:func:`psvs_sim.geometry.state_to_pose`). Every error on load is a
:class:`~psvs_sim.errors.FileFormatError` naming the file, the field and the sample index.
Files larger than :data:`MAX_FILE_BYTES` (64 MB, about three hours of teaching at 70 ms
with its truth) are refused before they are read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from psvs_sim.errors import FileFormatError, InvalidInputError
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.geometry import pose_to_state, states_to_poses
from psvs_sim.validation import finite_array, positive

SCHEMA = "psvs_sim.taught_path"
SCHEMA_VERSION = 1
UNITS = {"length": "mm", "angle": "deg", "time": "s"}
FRAME = "robot_base"
STATE_KEYS = ("x_mm", "y_mm", "z_mm", "thx_deg", "thy_deg", "thz_deg")
#: Largest path file read (bytes); a teach run writes about 20 MB an hour with its truth.
MAX_FILE_BYTES = 64 * 1024 * 1024
#: ``record_cycle_s`` must match the median sample step to this fraction.
CYCLE_TOLERANCE = 0.25
SAMPLE_KEYS = ("t_s",) + STATE_KEYS


@dataclass
class TaughtPath:
    """A recorded path: times (N,) s, states (N, 6) in the paper's units (mm, deg), frame robot base."""

    t_s: np.ndarray
    states: np.ndarray
    record_cycle_s: float
    provenance: dict = field(default_factory=dict)
    truth_states: np.ndarray | None = None

    def __post_init__(self):
        self.t_s = finite_array(self.t_s, "t_s", (None,))
        self.states = finite_array(self.states, "states", (len(self.t_s), 6))
        self.record_cycle_s = positive(self.record_cycle_s, "record_cycle_s")
        if len(self.t_s) < 2:
            raise InvalidInputError(f"a taught path needs at least 2 samples, got {len(self.t_s)}")
        bad = np.flatnonzero(np.diff(self.t_s) <= 0)
        if bad.size:
            raise InvalidInputError(f"t_s must increase strictly: sample {bad[0] + 1} is not after sample {bad[0]}")
        if self.truth_states is not None:
            self.truth_states = finite_array(self.truth_states, "truth_states", (len(self.t_s), 6))

    @classmethod
    def from_poses(cls, t_s, poses, record_cycle_s: float, provenance: dict | None = None, truth_poses=None) -> "TaughtPath":
        """From (N, 4, 4) poses in metres (``T_base_tob``)."""
        truth = None if truth_poses is None else np.array([pose_to_state(T) for T in truth_poses])
        return cls(t_s, np.array([pose_to_state(T) for T in poses]), record_cycle_s, dict(provenance or {}), truth)

    def poses(self) -> np.ndarray:
        """(N, 4, 4) poses in metres."""
        return states_to_poses(self.states)

    def truth_poses(self) -> np.ndarray | None:
        return None if self.truth_states is None else states_to_poses(self.truth_states)

    def __len__(self) -> int:
        return len(self.t_s)


def _rows(t_s, states) -> list[dict]:
    return [{"t_s": float(t), **{k: float(v) for k, v in zip(STATE_KEYS, s)}} for t, s in zip(t_s, states)]


def save_path(path, taught: TaughtPath) -> Path:
    """Write ``taught`` atomically (a crash never leaves a half-written file)."""
    payload = {
        "frame": FRAME,
        "record_cycle_s": float(taught.record_cycle_s),
        "samples": _rows(taught.t_s, taught.states),
        "provenance": taught.provenance,
    }
    if taught.truth_states is not None:
        payload["truth"] = _rows(taught.t_s, taught.truth_states)
    return write_json_document(path, SCHEMA, SCHEMA_VERSION, dict(UNITS), payload)


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FileFormatError(f"{where} must be a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:  # a JSON integer beyond any float
        raise FileFormatError(f"{where} is not finite ({repr(value):.40}...)") from None
    if not math.isfinite(x):
        raise FileFormatError(f"{where} is not finite ({value!r})")
    return x


def _parse_rows(rows, name: str, src: str) -> np.ndarray:
    if not isinstance(rows, list):
        raise FileFormatError(f"{src}: field {name!r} must be a list of samples, got {type(rows).__name__}")
    out = np.empty((len(rows), len(SAMPLE_KEYS)))
    for i, row in enumerate(rows):
        where = f"{name}[{i}]"
        if not isinstance(row, dict):
            raise FileFormatError(f"{src}: {where} must be an object with keys {list(SAMPLE_KEYS)}")
        for j, key in enumerate(SAMPLE_KEYS):
            if key not in row:
                raise FileFormatError(f"{src}: missing field {key!r} in {where}")
            out[i, j] = _number(row[key], f"{src}: {where}.{key}")
    return out


def load_path(path) -> TaughtPath:
    """Read and validate a taught-path file; raises :class:`FileFormatError` naming the field and sample."""
    src = str(path)
    size = Path(path).stat().st_size if Path(path).is_file() else 0
    if size > MAX_FILE_BYTES:
        raise FileFormatError(f"{src}: {size / 2**20:.0f} MB is more than the {MAX_FILE_BYTES / 2**20:.0f} MB a path file "
                              "may hold (about three hours of teaching at 70 ms); split the path")
    # JSON itself cannot hold NaN; Python's reader accepts the token, so the check below still matters.
    doc = read_json_document(path, SCHEMA, (SCHEMA_VERSION,))
    units = doc["units"]
    for key, want in UNITS.items():
        if units.get(key) != want:
            raise FileFormatError(f"{src}: field 'units.{key}' must be {want!r}, got {units.get(key)!r}")
    frame = require(doc, "frame", src)
    if frame != FRAME:
        raise FileFormatError(f"{src}: field 'frame' must be {FRAME!r}, got {frame!r}")
    cycle = _number(require(doc, "record_cycle_s", src), f"{src}: field 'record_cycle_s'")
    if cycle <= 0:
        raise FileFormatError(f"{src}: field 'record_cycle_s' must be > 0, got {cycle}")
    table = _parse_rows(require(doc, "samples", src), "samples", src)
    if len(table) < 2:
        raise FileFormatError(f"{src}: field 'samples' needs at least 2 samples, got {len(table)}")
    steps = np.diff(table[:, 0])
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise FileFormatError(
            f"{src}: samples[{i}].t_s = {table[i, 0]} is not after samples[{i - 1}].t_s = {table[i - 1, 0]} (timestamps must increase strictly)"
        )
    step = float(np.median(steps))
    if abs(step - cycle) > CYCLE_TOLERANCE * cycle:
        raise FileFormatError(f"{src}: field 'record_cycle_s' = {cycle:g} s contradicts the samples, which are "
                              f"{step:g} s apart (median step)")
    truth = None
    if "truth" in doc:
        truth_table = _parse_rows(doc["truth"], "truth", src)
        if len(truth_table) != len(table) or not np.array_equal(truth_table[:, 0], table[:, 0]):
            raise FileFormatError(f"{src}: field 'truth' must have the same timestamps as 'samples'")
        truth = truth_table[:, 1:]
    provenance = doc.get("provenance", {})
    if not isinstance(provenance, dict):
        raise FileFormatError(f"{src}: field 'provenance' must be an object")
    return TaughtPath(table[:, 0], table[:, 1:], cycle, provenance, truth)
