"""A controller in another process scored by ``psvs-sim evaluate --controller tcp://...`` and
by ``psvs-sim serve --suite``: the same rows as the in-process controller, a disconnect
recorded in its episode, bad input refused before any episode."""

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import psvs_sim  # noqa: F401  (registers the envs)
from psvs_sim.cli import main
from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.errors import InvalidInputError
from psvs_sim.evaluation import table
from psvs_sim.evaluation.controllers import parse_controller_spec
from psvs_sim.evaluation.suite import SCHEMA, SCHEMA_VERSION, UNITS
from psvs_sim.remote import Client
from psvs_sim.remote.observation import pose_vector

#: Two variations x two seeds, cut at 40 steps: four short episodes.
TINY = {"name": "tiny_tcp", "description": "a test suite", "base_scenario": "paradigm1_random",
        "episodes_per_variation": 2, "seed": 3, "max_episode_steps": 40,
        "sweeps": [{"axis": "latency_ms", "values": [0.0, 100.0], "scenario": {}}]}
EXE = str(Path(sys.executable).parent / "psvs-sim")
ENV = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("suite") / "tiny.json"
    path.write_text(json.dumps({"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "units": UNITS, "suite": TINY}))
    return path


def pbvs_client(address, leave_at=None) -> list:
    """PBVS in a psvs_sim.remote client, until the run is over or, with ``leave_at=(i, k)``,
    until it disconnects after ``k`` acts of its episode ``i`` (k None: after the episode,
    before the next reset); returns what it was told."""
    c = Client(address, timeout_s=300)
    policy = PBVSPolicy(1.0, c.hello["action"]["scale"])
    seen = []
    while True:
        obs = c.reset()
        if obs["type"] == "closed":
            seen.append(obs)
            break
        seen.append(obs["episode"])
        k = 0
        while not (obs["terminated"] or obs["truncated"]):
            if leave_at == (len(seen) - 1, k):
                c.conn.close()
                return seen
            obs = c.act(obs["cycle"], policy(pose_vector(obs)))
            k += 1
        if leave_at == (len(seen) - 1, None):
            break
    c.conn.close()
    return seen


def lines_by_controller(path) -> dict:
    """episodes.csv's lines, without the controller column, by controller."""
    out = {}
    for line in Path(path).read_text().splitlines()[1:]:
        controller, rest = line.split(",", 1)
        out.setdefault(controller, []).append(rest)
    return out


def listen_line(stream, words: str) -> str:
    """Read ``stream`` up to the line holding ``words`` (the process's other lines kept)."""
    lines = []
    while True:
        line = stream.readline()
        assert line, f"the command ended before printing {words!r}: {''.join(lines)}"
        lines.append(line)
        if words in line:
            return line


@pytest.fixture(scope="module")
def scored(tmp_path_factory, tiny):
    """``evaluate`` of a remote PBVS (port 0, the port read from stderr) and the in-process one."""
    out = tmp_path_factory.mktemp("runs") / "tcp"
    p = subprocess.Popen([EXE, "evaluate", "--suite", str(tiny), "--controller", "tcp://127.0.0.1:0",
                          "--controller", "pbvs", "--out", str(out), "--no-progress"],
                         stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        line = listen_line(p.stderr, "listens on tcp://")
        seen = pbvs_client(line.split("listens on ")[1].split(";")[0])
        err = p.communicate(timeout=300)[1]
    finally:
        p.kill()
    assert p.returncode == 0, err
    return out, seen, line + err


def test_a_remote_pbvs_gives_the_rows_of_the_in_process_one(scored):
    out, seen, err = scored
    lines = lines_by_controller(out / "episodes.csv")
    assert len(lines["pbvs"]) == 4 and lines["tcp://127.0.0.1:0"] == lines["pbvs"]
    remote = [r for r in table.read_rows(out / "episodes.csv") if r["controller"] == "tcp://127.0.0.1:0"]
    assert {r["end_reason"] for r in remote} == {"timeout"} and all(r["steps"] == 40 for r in remote)
    # the client was told each episode, then that the run was over, before the in-process episodes ran
    assert [(e["variation"], e["seed"], e["index"]) for e in seen[:4]] == [
        ("latency_ms=0", 3, 0), ("latency_ms=0", 4, 1), ("latency_ms=100", 3, 2), ("latency_ms=100", 4, 3)]
    assert seen[4]["type"] == "closed" and seen[4]["episodes"] == 4
    assert "controller 'tcp://127.0.0.1:0' connected" in err
    assert (out / "summary.json").is_file() and "tcp://127.0.0.1:0" in (out / "report.md").read_text()


def _five_pbvs_steps(scenario_file, seed):
    """The true error, time and peak speed after five PBVS steps of an episode, in-process."""
    env = gym.make("psvs_sim/Servo-v1", scenario=str(scenario_file), max_episode_steps=40)
    loop = env.unwrapped.session.loop
    loop.track_peaks = True
    policy = PBVSPolicy.for_env(env)
    obs, info = env.reset(seed=seed)
    for _ in range(5):
        obs, _, _, _, info = env.step(policy(obs))
    env.close()
    return info["true_position_error_mm"], info["sim_time_s"], loop.peak_velocity_ratio, loop.peak_acceleration_ratio


def test_serve_suite_records_a_disconnect_in_its_episode_and_plays_the_rest_with_the_next_client(
        tmp_path, tiny, scored):
    out = tmp_path / "served"
    p = subprocess.Popen([EXE, "serve", "--suite", str(tiny), "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        address = f"tcp://127.0.0.1:{int(p.stdout.readline())}"
        first = pbvs_client(address, leave_at=(1, 5))  # leaves in its second episode, after 5 acts
        second = pbvs_client(address, leave_at=(0, None))  # leaves between episodes: loses none
        third = pbvs_client(address)
        err = p.communicate(timeout=300)[1]
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert [[e.get("index") for e in c] for c in (first, second, third)] == [[0, 1], [2], [3, None]]
    assert [[e.get("seed") for e in c] for c in (first, second, third)] == [[3, 4], [3], [4, None]]
    gone = table.read_rows(out / "episodes.csv")[1]
    assert (gone["end_reason"], gone["steps"], gone["success"], gone["seed"]) == ("controller_disconnected", 5, 0, 4)
    assert "disconnected" in gone["detail"]
    # its figures are those of the fifth step, before the port braked the arm
    position_mm, time_s, peak_v, peak_a = _five_pbvs_steps(out / "scenarios" / "latency_ms=0.json", 4)
    assert gone["final_position_error_mm"] == pytest.approx(position_mm, abs=5e-5)
    assert gone["sim_time_s"] == pytest.approx(time_s, abs=5e-4)
    assert gone["peak_velocity_ratio"] == pytest.approx(peak_v, abs=5e-6)
    assert gone["peak_acceleration_ratio"] == pytest.approx(peak_a, abs=5e-6)
    served = lines_by_controller(out / "episodes.csv")["tcp://127.0.0.1:0"]
    reference = lines_by_controller(scored[0] / "episodes.csv")["pbvs"]
    assert [served[i] for i in (0, 2, 3)] == [reference[i] for i in (0, 2, 3)]
    assert "is gone; waiting on" in err and "left before its episode began" in err


def test_a_tcp_spec_is_parsed_before_any_episode_and_pickles():
    spec = parse_controller_spec("tcp://127.0.0.1:0")
    assert (spec.kind, spec.obs_mode, spec.action_mode, dict(spec.params)) == (
        "tcp", "pose", "twist", {"host": "127.0.0.1", "port": 0})
    assert pickle.loads(pickle.dumps(spec)) == spec
    assert dict(parse_controller_spec("tcp://[::1]:5555").params) == {"host": "::1", "port": 5555}
    for bad, words in (("tcp:127.0.0.1:5", "tcp://HOST:PORT"), ("tcp://127.0.0.1:70000", "must be in 0..65535"),
                       ("tcp://127.0.0.1:x", "must be an integer"), ("tcp://:5", "tcp://HOST:PORT")):
        with pytest.raises(InvalidInputError, match=words):
            parse_controller_spec(bad)
    env = gym.make("psvs_sim/Servo-v1")
    with pytest.raises(InvalidInputError, match="runs in another process"):
        spec.build(env)
    env.close()


def test_bad_remote_runs_are_refused_in_one_line_before_any_episode(tmp_path, tiny, capsys):
    run = ["--suite", str(tiny), "--out", str(tmp_path / "o")]
    evaluate = ["evaluate", *run, "--no-progress", "--controller"]
    for argv, words in (
            ([*evaluate, "tcp://127.0.0.1:0", "--workers", "2"], ("needs --engine local and --workers 1", "--workers 2")),
            ([*evaluate, "tcp://127.0.0.1:0", "--engine", "ray"], ("needs --engine local and --workers 1",
                                                                   "--engine ray")),
            ([*evaluate, "tcp://127.0.0.1:99999"], ("must be in 0..65535",)),
            ([*evaluate, "tcp:127.0.0.1:5"], ("tcp://HOST:PORT",)),
            ([*evaluate, "tcp://0.0.0.0:0"], ("needs a token",)),
            ([*evaluate, "tcp://127.0.0.1:0", "--step-timeout-s", "0"], ("--step-timeout-s must be a number > 0",)),
            ([*evaluate, "tcp://127.0.0.1:0", "--connect-timeout-s", "nan"], ("--connect-timeout-s must be",)),
            (["serve", "--suite", str(tiny)], ("--suite and --out go together",)),
            (["serve", *run, "--mode", "realtime"], ("a suite is played in lockstep",)),
            (["serve", *run, "--scenario", "paradigm1"], ("--scenario",))):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and f"psvs-sim {argv[0]}: error:" in err and all(w in err for w in words), err
    assert list(tmp_path.iterdir()) == []


def test_a_controller_that_never_connects_stops_the_run_before_anything_is_written(tmp_path, tiny, capsys):
    out = tmp_path / "o"
    argv = ["evaluate", "--suite", str(tiny), "--controller", "tcp://127.0.0.1:0", "--out", str(out),
            "--connect-timeout-s", "0.2", "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "listens on tcp://127.0.0.1:" in err[0] and "no controller connected to tcp://127.0.0.1:" in err[-1]
    assert "within 0.2 s" in err[-1] and list(tmp_path.iterdir()) == []
