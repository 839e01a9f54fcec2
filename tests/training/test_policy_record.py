"""policy.json: written and read back whole, refused field by field when wrong; a trained
policy acts on the scaled observation and adds PBVS's action under a residual."""

import json

import numpy as np
import pytest

from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.errors import FileFormatError, InvalidInputError
from psvs_sim.training.record import PolicyRecord, TrainedPolicy, load_record, record_path

RECORD = PolicyRecord("PPO", "psvs_sim/Servo-v1", "pose", "twist", (3,), (0.0, 1.0, -2.0), (0.05, 0.5, 4.0), 1.25,
                      "latency100_dropout20")


def test_round_trip(tmp_path):
    path = RECORD.save(tmp_path / "policy.json")
    assert path == record_path(tmp_path / "model.zip")
    assert load_record(path) == RECORD
    doc = json.loads(path.read_text())
    assert doc["schema"] == "psvs_sim.trained_policy" and doc["units"]["residual_pbvs_gain"] == "1/s"


@pytest.mark.parametrize("field, value, message", [
    ("obs_scale", [0.05, 0.0, 4.0], r"scales > 0"),
    ("obs_scale", [0.05, 0.5], r"obs_scale must be null or 3 finite numbers"),
    ("obs_offset", None, r"both null, or both given"),
    ("obs_offset", [0.0, float("nan"), 1.0], r"obs_offset must be null or 3 finite numbers"),
    ("residual_pbvs_gain", -1.0, r"residual_pbvs_gain must be null or a number > 0, got -1.0"),
    ("observation_shape", [3, 0], r"observation_shape must be a list of positive integers"),
    ("algo", "", r"policy.algo must be a non-empty string"),
])
def test_bad_records_are_named(tmp_path, field, value, message):
    path = RECORD.save(tmp_path / "policy.json")
    doc = json.loads(path.read_text())
    doc["policy"][field] = value
    path.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match=message):
        load_record(path)


def test_a_missing_field_is_named(tmp_path):
    path = RECORD.save(tmp_path / "policy.json")
    doc = json.loads(path.read_text())
    del doc["policy"]["scenario"]
    path.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match=r"must hold exactly the fields"):
        load_record(path)


class _Linear:
    """A stand-in for an SB3 model: ``predict`` returns ``W x`` (and records ``x``)."""

    def __init__(self, weights):
        self.weights, self.seen = np.asarray(weights, dtype=np.float64), []

    def predict(self, x, deterministic=True):
        self.seen.append(np.array(x))
        return self.weights @ x, None


def test_the_policy_sees_the_scaled_observation_and_adds_pbvs():
    record = PolicyRecord("PPO", "psvs_sim/Servo-v1", "pose", "twist", (20,), tuple([0.5] * 20), tuple([2.0] * 20),
                          0.8, "paradigm1_random")
    model = _Linear(np.eye(6, 20) * 0.1)
    scale = np.full(6, 0.05)
    pbvs = PBVSPolicy(0.8, scale)
    policy = TrainedPolicy(model, record, pbvs)
    obs = np.linspace(-0.02, 0.03, 20)
    obs[6] = 1.0
    action = policy(obs)
    np.testing.assert_allclose(model.seen[0], (obs - 0.5) / 2.0, rtol=1e-6)
    np.testing.assert_allclose(action, pbvs(obs) + 0.1 * (obs[:6] - 0.5) / 2.0, rtol=1e-6)
    with pytest.raises(InvalidInputError, match="a residual policy needs its PBVS"):
        TrainedPolicy(model, record, None)
