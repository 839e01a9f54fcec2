"""``psvs-sim tune`` end to end on a tiny suite: the study's trials scored as evaluate scores
the same episodes, the default as the first trial, resume, refused storages; Ray Tune's
engine (slow, ``[scale]``) on the same journal."""

import csv
import json

import pytest

from psvs_sim.cli import main
from psvs_sim.errors import InvalidInputError
from psvs_sim.evaluation.run import evaluate
from psvs_sim.evaluation.suite import SCHEMA, SCHEMA_VERSION, UNITS
from psvs_sim.tuning.objective import objective_value

optuna = pytest.importorskip("optuna")

from psvs_sim.tuning.study import prepare, tune  # noqa: E402  (needs optuna to run)

TINY = {"name": "tiny", "description": "a tune test suite", "base_scenario": "paradigm1_random",
        "episodes_per_variation": 2, "seed": 5, "max_episode_steps": 150,
        "sweeps": [{"axis": "start_translation_mm", "values": [10.0, 30.0], "scenario": {}}]}
SPACE = {"schema": "psvs_sim.tune_space", "schema_version": 1,
         "units": {"low": "1/s", "high": "1/s"},
         "parameters": {"gain": {"type": "float", "low": 0.5, "high": 3.0, "log": True}}}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("tune")
    (d / "tiny.json").write_text(json.dumps({"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "units": UNITS,
                                             "suite": TINY}))
    (d / "space.json").write_text(json.dumps(SPACE))
    return d


@pytest.fixture(scope="module")
def study(files):
    out = files / "study"
    run = prepare("pbvs", files / "space.json", files / "tiny.json")
    return out, run, tune(run, 3, out, progress=False)


def test_the_study_writes_its_report(study):
    out, run, result = study
    assert result["trials"] == 3
    for name in ("best.json", "trials.csv", "history.png", "importance.png", "study.journal"):
        assert (out / name).is_file(), name
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["trial"]) for r in rows] == [0, 1, 2]
    assert float(rows[0]["gain"]) == 1.0  # the default first: the baseline
    best = json.loads((out / "best.json").read_text())
    assert best["baseline"]["parameters"] == {"gain": 1.0}
    assert best["best"]["objective"] == pytest.approx(max(float(r["objective"]) for r in rows), rel=1e-8)
    assert len({r["objective"] for r in rows}) > 1  # the gain matters on this suite: the search has a slope
    assert best["baseline"]["objective_gain"] == pytest.approx(best["best"]["objective"] - float(rows[0]["objective"]))
    assert best["evaluate"].endswith("--episodes 2 --out FOLDER")


def test_a_trial_scores_what_evaluate_measures(study, files, tmp_path):
    """The best trial's objective, recomputed from a separate evaluate run of its spec."""
    out, run, result = study
    best = json.loads((out / "best.json").read_text())["best"]
    evaluate(files / "tiny.json", [best["controller"]], tmp_path / "ev", workers=1, progress=False)
    with open(tmp_path / "ev" / "episodes.csv", newline="") as f:
        rows = [{"success": int(r["success"]), "convergence_time_s": float(r["convergence_time_s"] or "nan"),
                 "final_position_error_mm": float(r["final_position_error_mm"])} for r in csv.DictReader(f)]
    assert len(rows) == 4
    assert objective_value("success-then-time", rows, 150 * 0.028) == pytest.approx(best["objective"], rel=1e-12)


def test_the_same_command_resumes_the_study(study, files):
    out, run, _ = study
    before = [(t.number, t.params) for t in optuna.load_study(
        study_name="psvs_sim", storage=optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(str(out / "study.journal")))).trials]
    result = tune(run, 4, out, progress=False)
    assert result["trials"] == 4
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(int(r["trial"]), {"gain": float(r["gain"])}) for r in rows[:3]] == \
        [(n, {"gain": pytest.approx(p["gain"], rel=1e-8)}) for n, p in before]
    assert float(rows[3]["gain"]) not in [p["gain"] for _, p in before]


def test_another_study_in_the_storage_is_refused(study, files, tmp_path):
    out, _, _ = study
    space = dict(SPACE, parameters={"gain": {"type": "float", "low": 0.5, "high": 2.0, "log": True}})
    (tmp_path / "other.json").write_text(json.dumps(space))
    other = prepare("pbvs", tmp_path / "other.json", files / "tiny.json")
    with pytest.raises(InvalidInputError, match=r"its study 'psvs_sim' searches another space than this command"):
        tune(other, 5, tmp_path / "o", storage=out / "study.journal", progress=False)
    (tmp_path / "junk.journal").write_text('{"not": "a journal"}\n')
    with pytest.raises(InvalidInputError, match=r"junk.journal is not an Optuna journal"):
        tune(other, 1, tmp_path / "o", storage=tmp_path / "junk.journal", progress=False)


def test_bad_commands_are_named_before_any_trial(files, tmp_path, capsys):
    args = ["tune", "--space", str(files / "space.json"), "--suite", str(files / "tiny.json"), "--out",
            str(tmp_path / "o"), "--no-progress"]
    assert main([*args, "--controller", "pbvs", "--trials", "0"]) != 0
    assert "--trials must be an integer >= 1, got 0" in capsys.readouterr().err
    assert main([*args, "--controller", "tcp://127.0.0.1:0", "--trials", "1"]) != 0
    assert "has no parameters to tune" in capsys.readouterr().err
    assert main([*args, "--controller", "pbvs-adaptive", "--trials", "1"]) != 0
    assert "the controller has no parameter 'gain'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_ray_tune_runs_trials_into_the_same_journal(files, tmp_path):
    pytest.importorskip("ray.tune")
    pytest.importorskip("ray.tune.search.optuna")
    run = prepare("pbvs", files / "space.json", files / "tiny.json")
    result = tune(run, 2, tmp_path / "ray", engine="ray", progress=False)
    assert result["trials"] == 2
    best = json.loads((tmp_path / "ray" / "best.json").read_text())
    assert best["baseline"]["parameters"] == {"gain": 1.0}  # Ray's search starts from the default too
    assert len(best["best"]["cells"]) == 2
