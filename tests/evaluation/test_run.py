"""``psvs-sim evaluate`` end to end on tiny suites: the same bytes whatever the workers,
resume, failures recorded per episode, suite-level errors before any episode."""

import json
import math
import shutil
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import psvs_sim  # noqa: F401  (registers the envs)
from psvs_sim.cli import main
from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.errors import FileFormatError, InvalidInputError
from psvs_sim.evaluation import table
from psvs_sim.evaluation.metrics import wilson_interval
from psvs_sim.evaluation.run import RUN_SCHEMA, SUMMARY_SCHEMA, evaluate
from psvs_sim.evaluation.suite import SCHEMA, SCHEMA_VERSION, UNITS, load_suite
from psvs_sim.fileio import read_json_document

#: Two axes, two values each, two seeds, episodes cut at 40 steps (1.1 s simulated): the
#: controllers get about halfway to the goal, enough for every column to be exercised.
TINY = {"name": "tiny", "description": "a test suite", "base_scenario": "paradigm1_random",
        "episodes_per_variation": 2, "seed": 3, "max_episode_steps": 40,
        "sweeps": [{"axis": "latency_ms", "values": [0.0, 100.0], "scenario": {}},
                   {"axis": "dropout_pct", "values": [0.0, 50.0], "scenario": {}}]}


def write_suite(path, record=TINY):
    path.write_text(json.dumps({"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "units": UNITS, "suite": record}))
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_suite(tmp_path_factory.mktemp("suite") / "tiny.json")


@pytest.fixture(scope="module")
def reference(tmp_path_factory, tiny):
    """The tiny suite for pbvs and ibvs in this process (workers=1)."""
    out = tmp_path_factory.mktemp("runs") / "w1"
    result = evaluate(tiny, ["pbvs", "ibvs"], out, workers=1, progress=False)
    return out, result


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "flaky_controllers.py").write_text(textwrap.dedent("""
        import numpy as np

        class NanOnThirdStep:
            def reset(self, info):
                self.calls = 0
            def act(self, obs):
                self.calls += 1
                return np.full(6, np.nan) if self.calls == 3 else np.zeros(6)

        def raises(obs):
            raise RuntimeError("lost the licence server")

        def five(obs):
            return np.zeros(5)

        class FailsToBuild:
            def __init__(self):
                raise OSError("no GPU")
    """))
    (tmp_path / "broken_module.py").write_text("import not_installed_anywhere\n")
    monkeypatch.syspath_prepend(str(tmp_path))


def test_the_run_writes_every_file_and_rows_in_the_canonical_order(reference, tiny):
    out, result = reference
    names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert names == ["convergence_cdf.png", "episodes.csv", "report.md", "run.json", "scenarios/dropout_pct=0.json",
                     "scenarios/dropout_pct=50.json", "scenarios/latency_ms=0.json", "scenarios/latency_ms=100.json",
                     "success_dropout_pct.png", "success_latency_ms.png", "suite.json", "suite_base_scenario.json",
                     "summary.json"]
    rows = table.read_rows(out / "episodes.csv")
    assert [(r["controller"], r["variation"], r["seed"]) for r in rows] == [
        (c, v, s) for c in ("pbvs", "ibvs") for v in ("latency_ms=0", "latency_ms=100", "dropout_pct=0",
                                                       "dropout_pct=50") for s in (3, 4)]
    assert result["episodes"] == 16
    assert all(r["steps"] == 40 and r["end_reason"] == "timeout" and r["sim_time_s"] == pytest.approx(40 * 0.028)
               for r in rows)
    # half the frames of a 50 % dropout are lost, none otherwise (40 cycles, about 67 frames at 60 Hz)
    dropped = {(r["controller"], r["variation"], r["seed"]): r["frames_dropped"] for r in rows}
    assert all(dropped[c, "dropout_pct=0", s] == 0 for c in ("pbvs", "ibvs") for s in (3, 4))
    assert all(20 <= dropped[c, "dropout_pct=50", s] <= 47 for c in ("pbvs", "ibvs") for s in (3, 4))
    # every controller starts its seed from the same pose (paired episodes)
    starts = {(r["variation"], r["seed"]): set() for r in rows}
    for r in rows:
        starts[r["variation"], r["seed"]].add(r["start_distance_mm"])
    assert all(len(s) == 1 for s in starts.values())
    assert len({r["start_distance_mm"] for r in rows if r["variation"] == "latency_ms=0"}) == 2
    # the repeat command and the saved suite give the same variations
    run = read_json_document(out / "run.json", RUN_SCHEMA, (1,))
    assert run["command"] == (f"psvs-sim evaluate --suite {out}/suite.json --controller pbvs --controller ibvs "
                              "--episodes 2 --out NEW_FOLDER")
    # a saved variation's scenario, stepped by hand with the policy, gives its row again
    env = gym.make("psvs_sim/Servo-v1", scenario=str(out / "scenarios" / "latency_ms=100.json"), max_episode_steps=40)
    policy = PBVSPolicy.for_env(env)
    obs, _ = env.reset(seed=4)
    for steps in range(1, 41):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
    env.close()
    row = next(r for r in rows if (r["controller"], r["variation"], r["seed"]) == ("pbvs", "latency_ms=100", 4))
    assert (steps, round(info["true_position_error_mm"], 4)) == (row["steps"], row["final_position_error_mm"])
    saved, original = load_suite(out / "suite.json"), load_suite(tiny)
    assert [v.scenario for v in saved.variations] == [v.scenario for v in original.variations]
    assert load_suite(out / "suite.json").record == {**TINY, "base_scenario": "suite_base_scenario.json"}


def test_summary_cells_agree_with_the_episode_rows(reference):
    out, _ = reference
    rows = table.read_rows(out / "episodes.csv")
    doc = read_json_document(out / "summary.json", SUMMARY_SCHEMA, (1,))
    cells = {(c["controller"], c["variation"]): c for c in doc["cells"]}
    assert len(cells) == 8
    for (controller, variation), cell in cells.items():
        mine = [r for r in rows if r["controller"] == controller and r["variation"] == variation]
        k = sum(r["success"] for r in mine)
        assert (cell["episodes"], cell["successes"]) == (len(mine), k)
        assert cell["success_rate_wilson95"] == pytest.approx(list(wilson_interval(k, len(mine))))
        assert cell["final_position_error_median_mm"] == pytest.approx(
            float(np.median([r["final_position_error_mm"] for r in mine])))
        assert cell["convergence_time_median_s"] is None  # none converged in 40 steps: JSON null, not NaN
    # nothing succeeds in 40 steps: every controller breaks at the first value of every axis
    assert doc["breakpoints"] == {c: {"latency_ms": 0.0, "dropout_pct": 0.0} for c in ("pbvs", "ibvs")}


def test_episodes_csv_is_byte_identical_for_one_and_two_workers(tmp_path, tiny, reference):
    out, _ = reference
    evaluate(tiny, ["pbvs", "ibvs"], tmp_path / "w2", workers=2, progress=False)
    assert (tmp_path / "w2" / "episodes.csv").read_bytes() == (out / "episodes.csv").read_bytes()
    assert (tmp_path / "w2" / "summary.json").read_bytes() == (out / "summary.json").read_bytes()


def test_resume_runs_only_the_missing_episodes_and_gives_the_same_file(tmp_path, tiny, reference, monkeypatch):
    out, _ = reference
    cut = tmp_path / "cut"
    shutil.copytree(out, cut)
    lines = (out / "episodes.csv").read_text().splitlines(keepends=True)
    kept = [lines[5], lines[1], lines[12]]  # in the order they finished, then a torn line
    (cut / "episodes.csv").write_text(lines[0] + "".join(kept) + lines[7][:30])
    for name in ("summary.json", "report.md"):
        (cut / name).unlink()
    ran = []
    import psvs_sim.evaluation.engines as engines

    execute = engines.execute
    monkeypatch.setattr(engines, "execute", lambda task: ran.append(task) or execute(task))
    evaluate(tiny, ["pbvs", "ibvs"], cut, workers=1, resume=True, progress=False)
    assert len(ran) == 16 - 3
    assert (cut / "episodes.csv").read_bytes() == (out / "episodes.csv").read_bytes()
    assert (cut / "summary.json").read_bytes() == (out / "summary.json").read_bytes()
    with pytest.raises(InvalidInputError, match="other controllers than this command"):
        evaluate(tiny, ["pbvs"], cut, resume=True, progress=False)
    with pytest.raises(InvalidInputError, match="other episodes per variation"):
        evaluate(tiny, ["pbvs", "ibvs"], cut, episodes=3, resume=True, progress=False)
    with pytest.raises(InvalidInputError, match="already holds a run: --resume continues it"):
        evaluate(tiny, ["pbvs", "ibvs"], cut, progress=False)
    with pytest.raises(InvalidInputError, match="holds no run to continue"):
        evaluate(tiny, ["pbvs"], tmp_path / "empty", resume=True, progress=False)


def test_a_failing_controller_is_recorded_per_episode_and_the_others_run(tmp_path, tiny, reference, user_module):
    out, _ = reference
    controllers = ["flaky_controllers:NanOnThirdStep", "flaky_controllers:raises", "flaky_controllers:five",
                   "flaky_controllers:FailsToBuild", "broken_module:act", "pbvs"]
    evaluate(tiny, controllers, tmp_path / "f", workers=1, progress=False)
    rows = table.read_rows(tmp_path / "f" / "episodes.csv")
    by = {c: [r for r in rows if r["controller"] == c] for c in controllers}
    assert all(len(v) == 8 for v in by.values())
    expected = {  # end reason, steps done before the failure, words of the detail
        "flaky_controllers:NanOnThirdStep": ("controller_nonfinite", 2, "non-finite action"),
        "flaky_controllers:raises": ("controller_raised", 0, "RuntimeError: lost the licence server"),
        "flaky_controllers:five": ("controller_bad_shape", 0, "shape (5,), expected (6,)"),
        "flaky_controllers:FailsToBuild": ("controller_build_failed", 0, "OSError: no GPU"),
        "broken_module:act": ("controller_import_failed", 0, "ModuleNotFoundError"),
    }
    for c, (reason, steps, words) in expected.items():
        assert {(r["end_reason"], r["steps"], r["success"]) for r in by[c]} == {(reason, steps, 0)}, c
        assert all(words in r["detail"] for r in by[c]), (c, by[c][0]["detail"])
    # the failures leave the other controller's episodes as they are alone
    pbvs_alone = [line for line in (out / "episodes.csv").read_text().splitlines() if line.startswith("pbvs,")]
    assert [line for line in (tmp_path / "f" / "episodes.csv").read_text().splitlines()
            if line.startswith("pbvs,")] == pbvs_alone
    nan_row = by["flaky_controllers:NanOnThirdStep"][0]
    assert math.isnan(nan_row["convergence_time_s"]) and nan_row["final_position_error_mm"] > 0
    assert math.isnan(by["broken_module:act"][0]["final_position_error_mm"])
    report = (tmp_path / "f" / "report.md").read_text()
    assert "controller_import_failed" in report and "controller_nonfinite" in report


def test_suite_level_errors_come_before_any_episode(tmp_path, tiny):
    bad = write_suite(tmp_path / "bad.json", {**TINY, "sweeps": [{"axis": "latency_ms", "values": [0.0, -5.0],
                                                                   "scenario": {}}]})
    out = tmp_path / "out"
    with pytest.raises(FileFormatError, match=r"suite.sweeps\[0\].values\[1\] must be >= 0"):
        evaluate(bad, ["pbvs"], out, progress=False)
    with pytest.raises(InvalidInputError, match="unknown controller spec 'ppo'"):
        evaluate(tiny, ["pbvs", "ppo"], out, progress=False)
    with pytest.raises(InvalidInputError, match="a controller is given twice"):
        evaluate(tiny, ["pbvs", "pbvs"], out, progress=False)
    with pytest.raises(InvalidInputError, match="--episodes must be an integer >= 1"):
        evaluate(tiny, ["pbvs"], out, episodes=0, progress=False)
    with pytest.raises(InvalidInputError, match="--ray-address needs --engine ray"):
        evaluate(tiny, ["pbvs"], out, ray_address="auto", progress=False)
    assert not out.exists()


def test_the_command_refuses_bad_input_in_one_line_before_any_work(tmp_path, tiny, capsys):
    (tmp_path / "a_file").write_text("keep")
    for argv, words in ((["--out", str(tmp_path / "a_file")], ("--out", "is a file")),
                        (["--out", str(tmp_path / "o"), "--controller", "pbvs:gian=1"], ("unknown parameter 'gian'",)),
                        (["--out", str(tmp_path / "o"), "--workers", "0"], ("--workers must be an integer >= 1",))):
        argv = ["evaluate", "--suite", str(tiny), "--controller", "pbvs", *argv, "--no-progress"]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "psvs-sim evaluate: error:" in err and all(w in err for w in words), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


@pytest.mark.slow
def test_the_ray_engine_writes_the_local_engines_file(tmp_path, tiny, reference):
    ray = pytest.importorskip("ray")
    out, _ = reference
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    try:
        evaluate(tiny, ["pbvs", "ibvs"], tmp_path / "ray", engine="ray", progress=False)
    finally:
        ray.shutdown()
    assert (tmp_path / "ray" / "episodes.csv").read_bytes() == (out / "episodes.csv").read_bytes()
    run = read_json_document(tmp_path / "ray" / "run.json", RUN_SCHEMA, (1,))
    assert run["engine"] == "ray" and run["versions"]["ray"] == ray.__version__


@pytest.mark.slow
def test_ctrl_c_prints_one_line_keeps_the_finished_episodes_and_resume_completes(tmp_path, tiny, reference):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    out, _ = reference
    exe = Path(sys.executable).parent / "psvs-sim"
    run = tmp_path / "run"
    argv = [str(exe), "evaluate", "--suite", str(tiny), "--controller", "pbvs", "--controller", "ibvs",
            "--out", str(run), "--workers", "2", "--no-progress"]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    p = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True, env=env)
    csv, t0 = run / "episodes.csv", time.monotonic()
    while not (csv.is_file() and len(csv.read_text().splitlines()) >= 3) and time.monotonic() - t0 < 300:
        time.sleep(0.1)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130
    assert err.strip().count("\n") == 0 and "interrupted (SIGINT); the finished episodes are kept in" in err, err
    kept = table.read_rows(csv)
    assert 2 <= len(kept) < 16 and not (run / "summary.json").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging folder left
    done = subprocess.run(argv + ["--resume"], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    assert csv.read_bytes() == (out / "episodes.csv").read_bytes()
