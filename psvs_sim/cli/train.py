"""``psvs-sim train``: learn a controller with Stable-Baselines3 (PPO or SAC) on the Servo
or Track task; see :mod:`psvs_sim.training.sb3`. The saved policy is a controller of
``psvs-sim evaluate`` (``--controller sb3:OUT/model.zip``)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from psvs_sim.cli.outputs import Terminated
from psvs_sim.training.env import TrainingEnv
from psvs_sim.training.sb3 import TrainPlan, train


def _image_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--image-size must be W,H in pixels, got {text!r}") from None
    if w < 36 or h < 36:  # NatureCNN's smallest input
        raise argparse.ArgumentTypeError(f"--image-size must be at least 36,36 px, got {text!r}")
    return w, h


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algo", choices=("ppo", "sac"), required=True, help="the SB3 algorithm")
    parser.add_argument("--task", choices=("servo", "track"), default="servo",
                        help="servo: Servo-v1 (default); track: Track-v1")
    parser.add_argument("--obs", choices=("pose", "features", "image"), default="pose",
                        help="the observation (Servo-v1's obs_mode; default pose)")
    parser.add_argument("--steps", type=int, required=True, help="env steps to train for, in all")
    parser.add_argument("--scenario", default=None,
                        help="a bundled scenario or a scenario file (default: the task's, paradigm1_random for servo)")
    parser.add_argument("--out", required=True, help="the run's folder (created if missing)")
    parser.add_argument("--seed", type=int, default=0, help="the seed of the learner and of the env (default 0)")
    parser.add_argument("--residual", action="store_true",
                        help="learn a correction added to PBVS's action (starts as PBVS; needs --obs pose)")
    parser.add_argument("--residual-gain", type=float, default=1.0, help="the PBVS gain under --residual (default 1)")
    parser.add_argument("--checkpoint-every", type=int, default=10_000, help="steps between checkpoints (default 10000)")
    parser.add_argument("--image-size", type=_image_size, default=(84, 84), metavar="W,H",
                        help="--obs image: the observed image's size in px (default 84,84)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--envs", type=int, default=1,
                        help="envs stepped in parallel, each in its own process (default 1; about one per free core)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    parser.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")


def run(args) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")

    plan = TrainPlan(args.algo, TrainingEnv(args.task, args.obs, args.scenario,
                                            args.residual_gain if args.residual else None, tuple(args.image_size)),
                     args.steps, args.seed, args.checkpoint_every, envs=args.envs)
    # run.json, the checkpoint and the curve go straight into --out (a Ctrl-C keeps them);
    # the end products are staged and land together when the command finishes
    finish_into = args.outputs.folder("--out", args.out)
    out = Path(args.out)
    try:
        result = train(plan, out, resume=args.resume, finish_into=finish_into, progress=not args.no_progress,
                       threads=args.threads)
    except (KeyboardInterrupt, Terminated) as exc:
        args.outputs.discard()
        signal = "SIGINT" if isinstance(exc, KeyboardInterrupt) else "SIGTERM"
        kept = (f"; the checkpoint and the curve so far are kept in {out} (--resume continues)"
                if (out / "checkpoint.zip").exists() else " before training started; nothing written")
        print(f"psvs-sim train: interrupted ({signal}){kept}", file=sys.stderr)
        return 130 if signal == "SIGINT" else 143
    r = result["result"]
    rate = r["success_rate_last_100_episodes"]
    print(f"train: {r['steps']} steps, {r['episodes']} episodes in {r['wall_time_this_session_s']:.0f} s"
          + ("" if rate is None else f"; success {rate:.2f} over the last 100 episodes")
          + f"; wrote {len(result['paths'])} files to {out} (evaluate it with --controller {r['controller']})",
          file=sys.stderr)
    return 0
