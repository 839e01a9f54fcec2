"""Search spaces read strictly against the controller's own parameters; the objectives
against their definitions (psvs_sim/tuning/objective.py) computed here by hand."""

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from psvs_sim.errors import ConfigError, InvalidInputError
from psvs_sim.evaluation.controllers import controller_parameters, parse_controller_spec
from psvs_sim.tuning.objective import objective_value
from psvs_sim.tuning.space import Dimension, load_space


def _space(tmp_path, parameters, **extra):
    path = tmp_path / "space.json"
    path.write_text(json.dumps({"schema": "psvs_sim.tune_space", "schema_version": 1,
                                "units": {"low": "the parameter's unit", "high": "the parameter's unit"},
                                "parameters": parameters, **extra}))
    return path


def _params(spec):
    return controller_parameters(parse_controller_spec(spec))


def test_a_space_over_each_builtin(tmp_path):
    dims = load_space(_space(tmp_path, {"gain": {"type": "float", "low": 0.25, "high": 4.0, "log": True},
                                        "interaction": {"type": "choice", "choices": ["current", "mean"]}}),
                      _params("ibvs"))
    assert dims == (Dimension("gain", "float", 0.25, 4.0, True), Dimension("interaction", "choice", choices=("current", "mean")))
    adaptive = _params("pbvs-adaptive")
    assert set(adaptive) == {"gain_at_0", "gain_at_inf", "slope_at_0"}
    assert load_space(_space(tmp_path, {"slope_at_0": {"type": "float", "low": 1, "high": 50, "log": False}}),
                      adaptive)[0].high == 50


def test_the_shipped_spaces_fit_their_controllers():
    from pathlib import Path

    docs = Path(__file__).resolve().parents[2] / "docs" / "spaces"
    for name, spec in (("pbvs_gain", "pbvs"), ("pbvs_adaptive", "pbvs-adaptive"), ("ibvs", "ibvs")):
        assert load_space(docs / f"{name}.json", _params(spec))


@pytest.mark.parametrize("spec, parameters, message", [
    ("pbvs", {"gian": {"type": "float", "low": 0.5, "high": 2, "log": False}},
     r"parameters.gian: the controller has no parameter 'gian' \(its parameters: \['gain'\]\)"),
    ("pbvs", {"gain": {"type": "float", "low": 2.0, "high": 2.0, "log": False}}, r"the range is empty \(low 2.0"),
    ("pbvs", {"gain": {"type": "float", "low": 0.0, "high": 2.0, "log": False}}, r"gain must be > 0, the range starts at 0"),
    ("pbvs", {"gain": {"type": "float", "low": -1, "high": 2.0, "log": True}}, r"a log range needs low > 0"),
    ("pbvs", {"gain": {"type": "float", "low": 1, "high": 2.0}}, r"must hold exactly \['type', 'low', 'high', 'log'\]"),
    ("pbvs", {"gain": {"type": "choice", "choices": []}}, r"non-empty list of distinct values"),
    ("pbvs", {"gain": {"type": "normal", "low": 1, "high": 2, "log": False}}, r"type must be one of"),
    ("ibvs", {"interaction": {"type": "choice", "choices": ["current", "psuedo"]}}, r"must be among \['current'"),
    ("ibvs", {"interaction": {"type": "float", "low": 0, "high": 1, "log": False}}, r"give it a 'choice' range"),
    ("pbvs", {}, r"'parameters' must be a non-empty object"),
])
def test_bad_spaces_are_named(tmp_path, spec, parameters, message):
    with pytest.raises(ConfigError, match=message):
        load_space(_space(tmp_path, parameters), _params(spec))


def test_a_user_class_is_tuned_by_its_keyword_parameters(tmp_path, monkeypatch):
    (tmp_path / "my_tuned.py").write_text(
        "class C:\n    obs_mode = 'pose'\n    def __init__(self, gain=1.0, window=3, smooth=True, name='x'):\n"
        "        self.gain, self.window = gain, window\n    def __call__(self, obs):\n        return obs[:6] * 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    params = _params("my_tuned:C")
    assert {n: p.kind for n, p in params.items()} == {"gain": "real", "window": "integer", "smooth": "bool"}
    dims = load_space(_space(tmp_path, {"window": {"type": "int", "low": 1, "high": 9, "log": False},
                                        "smooth": {"type": "choice", "choices": [True, False]}}), params)
    assert [d.kind for d in dims] == ["int", "choice"]
    with pytest.raises(ConfigError, match="window takes integers"):
        load_space(_space(tmp_path, {"window": {"type": "float", "low": 1, "high": 9, "log": False}}), params)


def test_an_unknown_field_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="unknown field 'trials'"):
        load_space(_space(tmp_path, {"gain": {"type": "float", "low": 1, "high": 2, "log": False}}, trials=3),
                   _params("pbvs"))


def _rows(successes, times):
    return [{"success": s, "convergence_time_s": t if s else math.nan, "final_position_error_mm": 0.1 * i}
            for i, (s, t) in enumerate(zip(successes, times))]


def test_objectives_by_hand():
    rows = _rows([1, 1, 0, 1], [2.0, 3.0, 0.0, 5.0])
    limit = 14.0
    # times with the failure at the limit: 2, 3, 5, 14 -> median 4
    assert objective_value("time", rows, limit) == -4.0
    assert objective_value("success", rows, limit) == 0.75
    assert objective_value("success-then-time", rows, limit) == pytest.approx(0.75 - 4.0 / (14.0 * 5))
    assert objective_value("final-error", rows, limit) == pytest.approx(-np.median([0.0, 0.1, 0.2, 0.3]))
    with pytest.raises(InvalidInputError, match="at least one episode"):
        objective_value("success", [], limit)


@given(n=st.integers(1, 40), k=st.data())
def test_one_more_success_beats_any_time(n, k):
    """success-then-time is lexicographic: k + 1 successes at the time limit beat k at 0 s."""
    k = k.draw(st.integers(0, n - 1))
    limit = 14.0
    slow = _rows([1] * (k + 1) + [0] * (n - k - 1), [limit] * n)
    fast = _rows([1] * k + [0] * (n - k), [0.0] * n)
    assert objective_value("success-then-time", slow, limit) > objective_value("success-then-time", fast, limit)
    # and between equal success rates the faster wins (once the median is a success's time)
    if k > 0:
        quicker = _rows([1] * k + [0] * (n - k), [1.0] * n)
        slower = _rows([1] * k + [0] * (n - k), [2.0] * n)
        a, b = (objective_value("success-then-time", r, limit) for r in (quicker, slower))
        assert a > b if 2 * k >= n else a == b  # the median holds a success's time once half succeed
