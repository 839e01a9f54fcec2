"""``policy.json``: what a trained policy needs to act again, beside its ``model.zip``.

Schema ``psvs_sim.trained_policy`` v1 (every field present, read strictly):

| field | content |
| --- | --- |
| ``algo`` | the Stable-Baselines3 class (``PPO``, ``SAC``) |
| ``env_id`` | the env it was trained on (``psvs_sim/Servo-v1``, ``psvs_sim/Track-v1``) |
| ``obs_mode``, ``action_mode`` | the env's modes (Servo-v1's tables) |
| ``observation_shape`` | the observation's shape (an image policy's size) |
| ``obs_offset``, ``obs_scale`` | the learner sees ``(obs - offset) / scale`` (:mod:`.observation`), or both null (images) |
| ``residual_pbvs_gain`` | null, or the PBVS gain whose action the policy's is added to (:mod:`.residual`) |
| ``scenario`` | the scenario it was trained on (a record of where it comes from) |

``psvs-sim evaluate --controller sb3:DIR/model.zip`` reads ``DIR/policy.json`` when it is
there (:class:`TrainedPolicy`), so a trained policy is evaluated with the scaling and the
residual it was trained with; a bare SB3 model file works as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from psvs_sim.errors import FileFormatError, InvalidInputError
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.training.observation import scale_observation
from psvs_sim.training.residual import residual_action

SCHEMA, SCHEMA_VERSION = "psvs_sim.trained_policy", 1
UNITS = {"obs_offset": "the unit of each observation entry (Servo-v1's observation tables)",
         "obs_scale": "the unit of each observation entry", "residual_pbvs_gain": "1/s"}
FIELDS = ("algo", "env_id", "obs_mode", "action_mode", "observation_shape", "obs_offset", "obs_scale",
          "residual_pbvs_gain", "scenario")
RECORD_NAME = "policy.json"


@dataclass(frozen=True)
class PolicyRecord:
    algo: str
    env_id: str
    obs_mode: str
    action_mode: str
    observation_shape: tuple[int, ...]
    obs_offset: tuple[float, ...] | None
    obs_scale: tuple[float, ...] | None
    residual_pbvs_gain: float | None
    scenario: str

    def save(self, path) -> Path:
        return write_json_document(path, SCHEMA, SCHEMA_VERSION, UNITS, {
            "policy": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}})

    def scaling(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self.obs_offset is None:
            return None
        return np.array(self.obs_offset), np.array(self.obs_scale)


def record_path(model_path) -> Path:
    """Where the record of the model at ``model_path`` is (beside it)."""
    return Path(model_path).with_name(RECORD_NAME)


def load_record(path) -> PolicyRecord:
    """Read and check a ``policy.json``; a bad field is a ``FileFormatError`` naming it."""
    doc = read_json_document(path, SCHEMA, (SCHEMA_VERSION,))
    p = require(doc, "policy", str(path))
    where = f"{path}: policy"
    if not isinstance(p, dict) or set(p) != set(FIELDS):
        have = sorted(p) if isinstance(p, dict) else p
        raise FileFormatError(f"{where} must hold exactly the fields {list(FIELDS)}, got {have}")
    for key in ("algo", "env_id", "obs_mode", "action_mode", "scenario"):
        if not isinstance(p[key], str) or not p[key]:
            raise FileFormatError(f"{where}.{key} must be a non-empty string, got {p[key]!r}")
    shape = p["observation_shape"]
    if not (isinstance(shape, list) and shape and all(isinstance(n, int) and n > 0 for n in shape)):
        raise FileFormatError(f"{where}.observation_shape must be a list of positive integers, got {shape!r}")
    scaling = []
    for key in ("obs_offset", "obs_scale"):
        v = p[key]
        if v is None:
            scaling.append(None)
            continue
        a = np.asarray(v, dtype=object)
        if a.shape != (int(np.prod(shape)),) or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        and np.isfinite(x) for x in v):
            raise FileFormatError(f"{where}.{key} must be null or {int(np.prod(shape))} finite numbers")
        scaling.append(tuple(float(x) for x in v))
    if (scaling[0] is None) != (scaling[1] is None) or (scaling[1] is not None and min(scaling[1]) <= 0):
        raise FileFormatError(f"{where}: obs_offset and obs_scale are both null, or both given with scales > 0")
    gain = p["residual_pbvs_gain"]
    if gain is not None and (isinstance(gain, bool) or not isinstance(gain, (int, float)) or not gain > 0):
        raise FileFormatError(f"{where}.residual_pbvs_gain must be null or a number > 0, got {gain!r}")
    return PolicyRecord(p["algo"], p["env_id"], p["obs_mode"], p["action_mode"], tuple(shape), scaling[0],
                        scaling[1], None if gain is None else float(gain), p["scenario"])


class TrainedPolicy:
    """A trained model as a controller ``obs -> action``: the record's scaling before the
    model, its residual PBVS after (``pbvs``: a :class:`~psvs_sim.control.policy.PBVSPolicy`
    matched to the env, or None without a residual)."""

    def __init__(self, model, record: PolicyRecord | None, pbvs=None, deterministic: bool = True):
        if record is not None and (record.residual_pbvs_gain is None) != (pbvs is None):
            raise InvalidInputError("a residual policy needs its PBVS, and only a residual policy has one")
        self.model, self.deterministic, self.pbvs = model, deterministic, pbvs
        self.scaling = None if record is None else record.scaling()

    def __call__(self, obs) -> np.ndarray:
        x = obs if self.scaling is None else scale_observation(obs, *self.scaling)
        a = self.model.predict(x, deterministic=self.deterministic)[0]
        return a if self.pbvs is None else residual_action(self.pbvs(obs), a)
