"""``psvs-sim train``: PPO or SAC (Stable-Baselines3) on a Servo or Track task.

A run's folder:

* ``run.json`` (schema ``psvs_sim.training_run`` v1), written first: the plan (algorithm,
  env, steps, seed, hyperparameters), the library versions and the command that repeats it;
* ``checkpoint.zip`` every ``checkpoint_every`` steps and when the run is interrupted (with
  ``policy.json`` beside it from the start: ``sb3:DIR/checkpoint.zip`` is a controller), and
  ``curve.csv`` (:mod:`.curve`) appended per finished episode: both straight into the folder,
  so that a Ctrl-C keeps them and ``--resume`` continues from the checkpoint (the curve's
  rows past it are dropped). SAC resumes with an empty replay buffer (SB3 writes buffers
  with pickle, which this package's files never hold) that refills before it trains on;
* at the end, together: ``model.zip`` (the policy: ``psvs-sim evaluate --controller
  sb3:DIR/model.zip``), ``policy.json`` (:mod:`.record`), ``curve.csv``, ``curve.png`` and
  ``training.json`` (steps, episodes, wall time, the last episodes' success rate).

The learner sees the scaled observation (:mod:`.observation`). ``--residual`` trains a
correction over PBVS (:mod:`.residual`) whose last layer starts at zero, with a small
initial exploration noise (:data:`RESIDUAL_LOG_STD`), so the first episodes are PBVS's.
Torch runs on the CPU with ``threads`` threads (default 1: the networks are small, and a
second thread mostly waits).
"""

from __future__ import annotations

import math
import os
import shlex
import time
from dataclasses import MISSING, asdict, dataclass, field, fields
from functools import partial
from pathlib import Path

from psvs_sim.errors import InvalidInputError
from psvs_sim.extras import import_extra
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.progress import Progress
from psvs_sim.provenance import library_versions
from psvs_sim.training.curve import CurveLog, read_curve, recent, plot_curve, write_curve
from psvs_sim.training.env import TrainingEnv

ALGOS = {"ppo": "PPO", "sac": "SAC"}
RUN_SCHEMA, RESULT_SCHEMA, SCHEMA_VERSION = "psvs_sim.training_run", "psvs_sim.training_result", 1
#: Each algorithm's hyperparameters (SB3's names); the run records them.
HYPERPARAMETERS = {
    "ppo": {"learning_rate": 3e-4, "n_steps": 2048, "batch_size": 128, "n_epochs": 10, "gamma": 0.99,
            "gae_lambda": 0.95, "clip_range": 0.2, "net_arch": [64, 64], "log_std_init": -1.0},
    "sac": {"learning_rate": 3e-4, "buffer_size": 300_000, "batch_size": 256, "learning_starts": 2000,
            "gamma": 0.99, "tau": 0.005, "train_freq": 1, "gradient_steps": 1, "net_arch": [128, 128]},
}
#: The initial log standard deviation of a residual policy's exploration (std 0.14 of the action range).
RESIDUAL_LOG_STD = -2.0


def sb3():
    """The ``stable_baselines3`` module, or an error naming the install."""
    return import_extra("stable_baselines3", "psvs-sim train", "Stable-Baselines3", "rl")


@dataclass(frozen=True)
class TrainPlan:
    """One training run: ``algo`` (``ppo``/``sac``), the env, ``steps`` in all, ``seed``."""

    algo: str
    env: TrainingEnv
    steps: int
    seed: int = 0
    checkpoint_every: int = 10_000
    hyperparameters: dict = field(default_factory=dict)
    envs: int = 1

    def __post_init__(self):
        if self.algo not in ALGOS:
            raise InvalidInputError(f"--algo must be one of {list(ALGOS)}, got {self.algo!r}")
        for name in ("steps", "checkpoint_every", "envs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidInputError(f"--{name.replace('_', '-')} must be an integer >= 1, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidInputError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if not self.hyperparameters:
            hp = dict(HYPERPARAMETERS[self.algo])
            if self.env.residual_gain is not None and self.algo == "ppo":
                hp["log_std_init"] = RESIDUAL_LOG_STD
            if self.env.residual_gain is not None and self.algo == "sac":
                hp["learning_starts"] = 0  # SAC's warm-up steps act uniformly at random: no PBVS left
            if self.algo == "ppo":  # n_steps is per env: the rollout keeps its size whatever the envs
                hp["n_steps"] = max(hp["batch_size"], hp["n_steps"] // self.envs)
            object.__setattr__(self, "hyperparameters", hp)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["env"]["image_size_px"] = list(self.env.image_size_px)
        return d


_PLAN_DEFAULTS = {f.name: f.default for f in fields(TrainPlan) if f.default is not MISSING}


def _new_model(plan: TrainPlan, env):
    hp = dict(plan.hyperparameters)
    policy_kwargs = {"net_arch": hp.pop("net_arch")}
    if "log_std_init" in hp:
        policy_kwargs["log_std_init"] = hp.pop("log_std_init")
    policy = "CnnPolicy" if plan.env.obs_mode == "image" else "MlpPolicy"
    model = getattr(sb3(), ALGOS[plan.algo])(policy, env, seed=plan.seed, device="cpu", verbose=0,
                                             policy_kwargs=policy_kwargs, **hp)
    if plan.env.residual_gain is not None:
        _zero_action_layer(model, plan.algo)
    return model


def _zero_action_layer(model, algo: str) -> None:
    """The policy's mean action starts at zero for every observation (a residual starts as
    PBVS); SAC's state-dependent log std starts at :data:`RESIDUAL_LOG_STD` (PPO's is the
    ``log_std_init`` parameter)."""
    import torch  # optional extra (rl, with SB3): imported only when training

    layer = model.policy.action_net if algo == "ppo" else model.actor.mu
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
        if algo == "sac":
            model.actor.log_std.weight.zero_()
            model.actor.log_std.bias.fill_(RESIDUAL_LOG_STD)


def _save_model(model, path: Path) -> Path:
    """``model.save`` into a temporary file beside ``path``, then renamed over it."""
    tmp = path.with_name(f".{path.stem}.tmp.zip")
    model.save(str(tmp))
    os.replace(tmp, path)
    return path


def _callback(*args):
    """The SB3 callback of a run: curve rows, checkpoints and progress lines (its class is
    made here: SB3's base class exists only when SB3 is installed)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Callback(BaseCallback):
        def __init__(self, log: CurveLog, checkpoint, every: int, total: int, progress: bool):
            super().__init__()
            self.log, self.checkpoint, self.every, self.total, self.progress = log, checkpoint, every, total, progress
            self.t0 = time.monotonic()
            self.bar = None

        def _on_training_start(self) -> None:
            self.next_checkpoint = (self.num_timesteps // self.every + 1) * self.every
            self.bar = Progress("train", self.total, self.num_timesteps, "steps", enabled=self.progress)
            self.shown = self.num_timesteps

        def _on_step(self) -> bool:
            ended = False
            for info in self.locals.get("infos", ()):
                ep = info.get("episode")
                if ep is not None:
                    ended = True
                    self.log.append({"timesteps": self.num_timesteps, "episode": len(self.log.rows) + 1,
                                     "wall_time_s": round(time.monotonic() - self.t0, 3),
                                     "return": float(ep["r"]), "length_steps": int(ep["l"]),
                                     "success": int(bool(info.get("is_success"))),
                                     "lost": int(bool(info.get("lost")))})
            if self.num_timesteps >= self.next_checkpoint:
                self.checkpoint()
                self.next_checkpoint += self.every
            text = None
            if ended:
                success, mean_return = recent(self.log.rows)
                text = (f"last {min(len(self.log.rows), 20)} episodes: success {success:.2f}, "
                        f"return {mean_return:.1f}")
            self.bar.update(self.num_timesteps - self.shown, text)
            self.shown = self.num_timesteps
            return True

        def close(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return Callback(*args)


def train(plan: TrainPlan, out, resume: bool = False, finish_into=None, progress: bool = True,
          threads: int = 1) -> dict:
    """Run (or ``resume``) ``plan`` into ``out`` (module docstring); the end products go into
    ``finish_into`` (default ``out``). Returns ``{"paths": [...], "result": {...}}``."""
    algo_cls = getattr(sb3(), ALGOS[plan.algo])
    # optional extra (rl): SB3 and torch are imported only when training
    from stable_baselines3.common.monitor import Monitor

    import torch

    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InvalidInputError(f"--threads must be an integer >= 1, got {threads!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"--out {out} exists and is not a folder")
    run_path, ckpt_path, curve_path = out / "run.json", out / "checkpoint.zip", out / "curve.csv"
    record = {"plan": plan.to_dict()}
    if resume:
        if not run_path.is_file() or not ckpt_path.is_file():
            raise InvalidInputError(f"--resume: {out} holds no training run to continue (run.json and checkpoint.zip)")
        before_doc = read_json_document(run_path, RUN_SCHEMA, (SCHEMA_VERSION,))
        # a plan field added since the run was written has its default there
        before = {**_PLAN_DEFAULTS, **require(before_doc, "plan", str(run_path))}
        # --steps may grow or shrink (train on, or stop sooner); everything else is the run's
        changed = sorted(k for k in record["plan"] if k != "steps" and before.get(k) != record["plan"][k])
        if changed:
            raise InvalidInputError(f"--resume: the run in {out} has another {', '.join(changed)} than this command; "
                                    "give the same options (only --steps may change)")
    elif run_path.exists() or ckpt_path.exists():
        raise InvalidInputError(f"{out} already holds a training run: --resume continues it, or choose another --out")
    if resume and before.get("steps") != plan.steps:
        write_json_document(run_path, RUN_SCHEMA, SCHEMA_VERSION, {"steps": "env steps"},
                            {**{k: v for k, v in before_doc.items() if k not in ("schema", "schema_version", "units")},
                             **record, "command": shlex.join(_command(plan, "NEW_FOLDER"))})
    torch.set_num_threads(threads)
    if plan.envs == 1:
        env = Monitor(plan.env.make())
        policy_record = plan.env.record(env.env, ALGOS[plan.algo])
    else:
        from psvs_sim.training.sb3_vec_env import PSVSVecEnv  # needs the optional extra (rl)

        one = plan.env.make()
        policy_record = plan.env.record(one, ALGOS[plan.algo])
        one.close()
        env = PSVSVecEnv(partial(_monitored, plan.env), plan.envs)
    if resume:
        model = algo_cls.load(str(ckpt_path), env=env, device="cpu")
        rows = [r for r in read_curve(curve_path) if r["timesteps"] <= model.num_timesteps] \
            if curve_path.is_file() else []
    else:
        model = _new_model(plan, env)
        rows = []
        out.mkdir(parents=True, exist_ok=True)
        write_json_document(run_path, RUN_SCHEMA, SCHEMA_VERSION, {"steps": "env steps"}, {
            **record, "versions": library_versions(("stable-baselines3", "torch")),
            "command": shlex.join(_command(plan, "NEW_FOLDER"))})
        policy_record.save(out / "policy.json")  # beside the checkpoint: it is a controller too
    log = CurveLog(curve_path, rows)
    title = f"{ALGOS[plan.algo]} on {plan.env.env_id} ({plan.env.obs_mode}{', residual' if plan.env.residual_gain else ''})"

    def checkpoint() -> None:
        _save_model(model, ckpt_path)

    t0 = time.monotonic()
    done_before = model.num_timesteps
    callback = _callback(log, checkpoint, plan.checkpoint_every, plan.steps, progress)
    try:
        if model.num_timesteps < plan.steps:
            model.learn(plan.steps - model.num_timesteps, reset_num_timesteps=False, progress_bar=False,
                        callback=callback)
    except BaseException:  # Ctrl-C, SIGTERM or a failure: what is learned so far is kept
        callback.close()
        checkpoint()
        log.close()
        env.close()
        raise
    callback.close()
    log.close()
    env.close()
    checkpoint()
    wall = time.monotonic() - t0
    final = out if finish_into is None else Path(finish_into)
    paths = [_save_model(model, final / "model.zip"), policy_record.save(final / "policy.json"),
             write_curve(final / "curve.csv", log.rows), plot_curve(final / "curve.png", log.rows, title)]
    success, mean_return = recent(log.rows, 100)
    result = {"steps": model.num_timesteps, "steps_this_session": model.num_timesteps - done_before,
              "wall_time_this_session_s": round(wall, 1), "episodes": len(log.rows),
              "success_rate_last_100_episodes": None if math.isnan(success) else success,
              "mean_return_last_100_episodes": None if math.isnan(mean_return) else mean_return,
              "controller": f"sb3:{out / 'model.zip'}"}
    paths.append(write_json_document(final / "training.json", RESULT_SCHEMA, SCHEMA_VERSION,
                                     {"wall_time_this_session_s": "s", "steps": "env steps"}, {"result": result}))
    return {"paths": paths, "result": result}


def _monitored(training_env: TrainingEnv):
    """One env of the vector env (built in its worker process), with SB3's episode monitor."""
    from stable_baselines3.common.monitor import Monitor  # optional extra (rl)

    return Monitor(training_env.make())


def _command(plan: TrainPlan, out: str) -> list[str]:
    cmd = ["psvs-sim", "train", "--algo", plan.algo, "--task", plan.env.task, "--obs", plan.env.obs_mode,
           "--steps", str(plan.steps), "--seed", str(plan.seed), "--checkpoint-every", str(plan.checkpoint_every),
           "--envs", str(plan.envs), "--out", out]
    if plan.env.scenario is not None:
        cmd += ["--scenario", plan.env.scenario]
    if plan.env.residual_gain is not None:
        cmd += ["--residual", "--residual-gain", f"{plan.env.residual_gain:g}"]
    if plan.env.obs_mode == "image":
        cmd += ["--image-size", ",".join(map(str, plan.env.image_size_px))]
    return cmd
