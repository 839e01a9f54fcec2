"""The learners themselves (slow; each needs its optional extra: ``[rl]`` for SB3, ``[scale]``
for RLlib): ``psvs-sim train`` end to end with its files, ``--resume`` and a residual model
that starts as PBVS; a few PPO iterations of RLlib on a local Ray through the env creator.
Without the extras, the commands' errors name the install (these run in the default suite)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import psvs_sim  # noqa: F401  (registers the envs)
from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.errors import InvalidInputError
from psvs_sim.evaluation.controllers import parse_controller_spec
from psvs_sim.training.env import TrainingEnv


EXE = shutil.which("psvs-sim", path=str(Path(sys.executable).parent)) or shutil.which("psvs-sim")


def _psvs_sim(*args, cwd):
    assert EXE, "psvs-sim is not installed next to this Python"
    return subprocess.run([EXE, *args], cwd=cwd, capture_output=True, text=True, timeout=1200)


@pytest.mark.parametrize("module, command, install", [
    ("stable_baselines3", ["train", "--algo", "ppo", "--steps", "10", "--out", "run"], r'pip install -e ".[rl]"'),
    ("optuna", ["tune", "--controller", "pbvs", "--space", "s.json", "--suite", "quick", "--trials", "1", "--out", "o"],
     r'pip install -e ".[tune]"'),
])
def test_a_missing_extra_names_its_install(tmp_path, monkeypatch, module, command, install, capsys):
    from psvs_sim import cli

    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    assert cli.main(command + ["--no-progress"]) != 0
    err = capsys.readouterr().err
    assert install in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_rllib_without_ray_names_its_install(monkeypatch):
    from psvs_sim.training import rllib

    monkeypatch.setitem(sys.modules, "ray.tune.registry", None)
    with pytest.raises(InvalidInputError, match=r'needs Ray, an optional extra: pip install -e "\.\[scale\]"'):
        rllib.register()


@pytest.mark.slow
def test_train_writes_a_controller_and_resumes(tmp_path):
    pytest.importorskip("stable_baselines3")
    common = ["train", "--algo", "ppo", "--obs", "pose", "--checkpoint-every", "2048", "--out", "run", "--no-progress"]
    first = _psvs_sim(*common, "--steps", "2048", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    run = tmp_path / "run"
    for name in ("model.zip", "checkpoint.zip", "policy.json", "curve.csv", "curve.png", "run.json", "training.json"):
        assert (run / name).is_file(), name
    result = json.loads((run / "training.json").read_text())["result"]
    assert result["steps"] == 2048 and result["episodes"] >= 1
    assert json.loads((run / "run.json").read_text())["command"].startswith("psvs-sim train --algo ppo")
    rows = (run / "curve.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,episode") and len(rows) - 1 == result["episodes"]

    again = _psvs_sim(*common, "--steps", "2048", cwd=tmp_path)  # the folder holds a run
    assert again.returncode != 0 and "--resume continues it" in again.stderr

    other = _psvs_sim(*common[:-3], "--seed", "1", "--out", "run", "--no-progress", "--steps", "4096", "--resume",
                      cwd=tmp_path)
    assert other.returncode != 0 and "another seed than this command" in other.stderr
    more = _psvs_sim(*common, "--steps", "4096", "--resume", cwd=tmp_path)  # train on from the checkpoint
    assert more.returncode == 0, more.stderr
    result = json.loads((run / "training.json").read_text())["result"]
    assert (result["steps"], result["steps_this_session"]) == (4096, 2048)
    assert json.loads((run / "run.json").read_text())["plan"]["steps"] == 4096
    steps = [int(r.split(",")[0]) for r in (run / "curve.csv").read_text().splitlines()[1:]]
    assert steps == sorted(steps) and steps[-1] > 2048 and len(steps) == result["episodes"]

    spec = parse_controller_spec(f"sb3:{run / 'model.zip'}")
    assert (spec.obs_mode, spec.action_mode) == ("pose", "twist")
    env = gym.make("psvs_sim/Servo-v1", obs_mode="pose")
    controller = spec.build(env)
    obs, _ = env.reset(seed=0)
    assert controller.act(obs).shape == (6,)


@pytest.mark.slow
def test_a_residual_model_starts_as_pbvs(tmp_path):
    """With a zero learning rate the saved model is the zero-initialised one: as a
    controller (its policy.json: scaling and residual) it acts exactly as PBVS."""
    pytest.importorskip("stable_baselines3")
    from psvs_sim.training.sb3 import HYPERPARAMETERS, TrainPlan, train

    hp = {**HYPERPARAMETERS["ppo"], "learning_rate": 0.0, "n_steps": 64, "batch_size": 64, "n_epochs": 1}
    plan = TrainPlan("ppo", TrainingEnv(obs_mode="pose", residual_gain=1.3), 64, checkpoint_every=64,
                     hyperparameters=hp)
    train(plan, tmp_path / "run", progress=False)
    env = gym.make("psvs_sim/Servo-v1", obs_mode="pose")
    controller = parse_controller_spec(f"sb3:{tmp_path / 'run' / 'model.zip'}").build(env)
    pbvs = PBVSPolicy.for_env(env, 1.3)
    obs, _ = env.reset(seed=2)
    for _ in range(10):
        action = controller.act(obs)
        np.testing.assert_allclose(action, pbvs(obs), rtol=0, atol=1e-12)
        obs, *_ = env.step(action)


@pytest.mark.slow
def test_rllib_ppo_iterates_on_a_local_ray():
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.rllib")
    from ray.rllib.algorithms.ppo import PPOConfig

    from psvs_sim.training.rllib import register

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    try:
        config = (PPOConfig().environment(register(), env_config={"obs_mode": "pose", "residual_gain": 1.0})
                  .env_runners(num_env_runners=0, rollout_fragment_length=200)
                  .training(train_batch_size_per_learner=200, minibatch_size=100, num_epochs=1)
                  .debugging(seed=0))
        algo = config.build_algo()
        results = [algo.train() for _ in range(3)]
        algo.stop()
    finally:
        ray.shutdown()
    assert [r["training_iteration"] for r in results] == [1, 2, 3]
    assert results[-1]["num_env_steps_sampled_lifetime"] == 600
    runners = results[-1]["env_runners"]
    assert runners["num_episodes_lifetime"] >= 1 and np.isfinite(runners["episode_return_mean"])


@pytest.mark.slow
def test_ctrl_c_keeps_the_checkpoint_and_the_curve(tmp_path):
    pytest.importorskip("stable_baselines3")
    import signal
    import time

    proc = subprocess.Popen([EXE, "train", "--algo", "ppo", "--steps", "100000", "--checkpoint-every", "2048",
                             "--out", "run"], cwd=tmp_path, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            text=True)
    run = tmp_path / "run"
    deadline = time.monotonic() + 600
    while not (run / "checkpoint.zip").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.5)
    assert (run / "checkpoint.zip").exists()
    proc.send_signal(signal.SIGINT)
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 130
    said = [line for line in err.strip().splitlines() if not line.startswith("train [")]  # progress lines
    assert len(said) == 1 and "interrupted (SIGINT)" in said[0] and "--resume continues" in said[0], err
    assert "Traceback" not in err
    names = sorted(p.name for p in run.iterdir())
    assert names == ["checkpoint.zip", "curve.csv", "policy.json", "run.json"]  # no model.zip: the run did not end
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left behind


@pytest.mark.slow
def test_parallel_envs_share_one_rollout(tmp_path):
    pytest.importorskip("stable_baselines3")
    done = _psvs_sim("train", "--algo", "ppo", "--envs", "2", "--steps", "2048", "--out", "run", "--no-progress",
                     cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    plan = json.loads((tmp_path / "run" / "run.json").read_text())["plan"]
    assert plan["envs"] == 2 and plan["hyperparameters"]["n_steps"] == 1024  # 2 x 1024: the one-env rollout
    result = json.loads((tmp_path / "run" / "training.json").read_text())["result"]
    # both envs' episodes (at most 500 steps each) reach the curve: at least 2 x 1024 / 500 of them
    assert result["steps"] == 2048 and result["episodes"] >= 4
