"""The taught-path file: round trip, and every bad input named by field and sample."""

import json

import numpy as np
import pytest

from psvs_sim.errors import FileFormatError, InvalidInputError
from psvs_sim.geometry import state_to_pose
from psvs_sim.pathfile import TaughtPath, load_path, save_path


def _taught(n=5):
    t = np.arange(n) * 0.07
    states = np.column_stack([125 + 10 * t, 1126.5 + t, 121.375 - t, np.full(n, 162.971), np.full(n, 1.293), 0.405 + t])
    return TaughtPath(t, states, 0.07, {"seed": 3, "shape": "trapezium"}, truth_states=states + 0.01)


def test_round_trip(tmp_path):
    taught = _taught()
    f = save_path(tmp_path / "p.json", taught)
    back = load_path(f)
    assert np.array_equal(back.t_s, taught.t_s) and np.allclose(back.states, taught.states, atol=1e-12)
    assert np.allclose(back.truth_states, taught.truth_states)
    assert np.allclose(back.truth_poses()[1], state_to_pose(taught.truth_states[1]))
    assert back.record_cycle_s == 0.07 and back.provenance == {"seed": 3, "shape": "trapezium"}
    assert np.allclose(back.poses()[2], state_to_pose(taught.states[2]))
    doc = json.loads(f.read_text())
    assert doc["units"] == {"length": "mm", "angle": "deg", "time": "s"} and doc["frame"] == "robot_base"
    assert set(doc["samples"][0]) == {"t_s", "x_mm", "y_mm", "z_mm", "thx_deg", "thy_deg", "thz_deg"}
    assert [p.name for p in tmp_path.iterdir()] == ["p.json"]  # no temporary left behind


def _write_bad(tmp_path, edit):
    f = save_path(tmp_path / "p.json", _taught())
    doc = json.loads(f.read_text())
    edit(doc)
    f.write_text(json.dumps(doc))  # json.dumps writes NaN as the (non-standard) token NaN
    return f


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d["samples"][3].pop("thy_deg"), r"missing field 'thy_deg' in samples\[3\]"),
        (lambda d: d["samples"][2].__setitem__("x_mm", float("nan")), r"samples\[2\]\.x_mm is not finite"),
        (lambda d: d["samples"][4].__setitem__("t_s", 0.1), r"samples\[4\]\.t_s = 0.1 is not after samples\[3\]"),
        (lambda d: d["samples"][1].__setitem__("t_s", 0.0), r"samples\[1\]\.t_s"),
        (lambda d: d["units"].__setitem__("length", "m"), r"'units.length' must be 'mm', got 'm'"),
        (lambda d: d["units"].__setitem__("angle", "rad"), r"'units.angle' must be 'deg'"),
        (lambda d: d.__setitem__("samples", d["samples"][:1]), r"at least 2 samples, got 1"),
        (lambda d: d.pop("record_cycle_s"), r"missing field 'record_cycle_s'"),
        (lambda d: d.__setitem__("frame", "camera"), r"'frame' must be 'robot_base'"),
        (lambda d: d["samples"][0].__setitem__("z_mm", "12"), r"samples\[0\]\.z_mm must be a number"),
        (lambda d: d.__setitem__("schema_version", 99), r"schema_version"),
        (lambda d: d["truth"][1].__setitem__("t_s", 5.0), r"'truth' must have the same timestamps"),
    ],
)
def test_bad_files_name_the_field_and_sample(tmp_path, edit, message):
    with pytest.raises(FileFormatError, match=message):
        load_path(_write_bad(tmp_path, edit))


def test_not_json_and_missing_file(tmp_path):
    (tmp_path / "x.json").write_text('{"schema": "psvs_sim.taught_path", "samples": [')
    with pytest.raises(FileFormatError, match="not valid JSON"):
        load_path(tmp_path / "x.json")
    with pytest.raises(FileFormatError, match="no such file"):
        load_path(tmp_path / "missing.json")


def test_in_memory_path_is_validated_too():
    with pytest.raises(InvalidInputError, match="at least 2 samples"):
        TaughtPath([0.0], np.zeros((1, 6)), 0.07)
    with pytest.raises(InvalidInputError, match="sample 2 is not after sample 1"):
        TaughtPath([0.0, 0.1, 0.1], np.zeros((3, 6)), 0.07)


def test_a_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    f = save_path(tmp_path / "p.json", _taught())
    before = f.read_bytes()
    import psvs_sim.fileio as fileio

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(fileio.os, "fsync", boom)
    with pytest.raises(OSError):
        save_path(f, _taught(9))
    assert f.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["p.json"]
