"""``psvs-sim replay`` with bad path files: a clear error naming the problem, exit 2, the arm never moves, no output written."""

import json

import numpy as np
import pytest

from psvs_sim.cli import main
from psvs_sim.pathfile import TaughtPath, save_path


@pytest.fixture()
def good_file(tmp_path, goal):
    _, _, T_goal = goal
    t = np.arange(8) * 0.07
    poses = np.array([T_goal.copy() for _ in t])
    poses[:, 0, 3] += 0.002 * np.arange(8)
    return save_path(tmp_path / "p.json", TaughtPath.from_poses(t, poses, 0.07))


def _edit(path, fn):
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    "fn, message",
    [
        (lambda d: d["samples"][2].pop("z_mm"), "missing field 'z_mm' in samples[2]"),
        (lambda d: d["samples"][5].__setitem__("thx_deg", float("nan")), "samples[5].thx_deg is not finite"),
        (lambda d: d["samples"][3].__setitem__("t_s", 0.0), "samples[3].t_s = 0.0 is not after samples[2]"),
        (lambda d: d["units"].__setitem__("length", "inch"), "'units.length' must be 'mm'"),
        (lambda d: d.__setitem__("samples", d["samples"][:1]), "at least 2 samples"),
        # one sample 5 m off is an outlier the smoothing would pass by: refused by name
        (lambda d: d["samples"][4].__setitem__("y_mm", d["samples"][4]["y_mm"] + 5000.0), "samples[4] (t = 0.280 s)"),
        # the whole path 5 m off is no outlier but out of reach: the recorded samples are named
        (lambda d: [s.__setitem__("y_mm", s["y_mm"] + 5000.0) for s in d["samples"]], "recorded sample 0"),
    ],
)
def test_bad_path_file(tmp_path, good_file, capsys, monkeypatch, fn, message):
    import psvs_sim.teach.replay_report as replay_report

    def must_not_run(*a, **k):
        raise AssertionError("the arm moved")

    monkeypatch.setattr(replay_report, "run_replay", must_not_run)
    out = tmp_path / "out"
    code = main(["replay", str(_edit(good_file, fn)), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and message in err, err
    assert not out.exists()


def test_speed_must_be_positive(tmp_path, good_file, capsys):
    assert main(["replay", str(good_file), "--out", str(tmp_path / "o"), "--speed", "-1"]) == 2
    assert "--speed must lie in [0.1, 10.0]" in capsys.readouterr().err


def test_teach_bad_arguments(tmp_path, capsys):
    assert main(["teach", "--out", str(tmp_path / "p.json"), "--seed", "-3"]) == 2
    assert "seed must lie in" in capsys.readouterr().err
    (tmp_path / "pts.csv").write_text("x_mm,y_mm\n1,2\n")
    assert main(["teach", "--out", str(tmp_path / "p.json"), "--points", str(tmp_path / "pts.csv")]) == 2
    assert "missing 'z_mm'" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()
