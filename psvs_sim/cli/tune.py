"""``psvs-sim tune``: search a controller's parameters with Optuna over an evaluation suite
(best.json, trials.csv, history.png, importance.png); see :mod:`psvs_sim.tuning.study`."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from psvs_sim.cli.outputs import Terminated
from psvs_sim.tuning.study import optuna_module, prepare, tune


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controller", required=True, metavar="SPEC",
                        help="the controller whose parameters are searched: pbvs, pbvs-adaptive, ibvs or module:attr "
                             "(a class), with fixed parameters as in evaluate (e.g. ibvs:interaction=mean)")
    parser.add_argument("--space", required=True, help="the search space file (schema psvs_sim.tune_space v1)")
    parser.add_argument("--suite", required=True, help="a bundled suite (quick, default) or a suite file")
    parser.add_argument("--trials", type=int, required=True, help="complete trials the study should hold")
    parser.add_argument("--out", required=True, help="output folder (created if missing)")
    parser.add_argument("--storage", default=None,
                        help="the study's Optuna journal file (default OUT/study.journal); processes that share it "
                             "share the study")
    parser.add_argument("--study", default="psvs_sim", help="the study's name in the storage (default psvs_sim)")
    parser.add_argument("--objective", default="success-then-time",
                        help="success-then-time (default), success, time or final-error")
    parser.add_argument("--episodes", type=int, default=None,
                        help="seeded episodes per variation (default: the suite's)")
    parser.add_argument("--workers", type=int, default=1,
                        help="optuna engine: processes for a trial's episodes; ray: trials at a time (default 1)")
    parser.add_argument("--engine", choices=("optuna", "ray"), default="optuna",
                        help='optuna: trials in this process (default); ray: Ray Tune trials (pip install -e ".[scale]")')
    parser.add_argument("--ray-address", default=None, help="a Ray cluster (e.g. auto); default a local Ray")
    parser.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0; processes sharing one --storage each need their own)")
    parser.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")


def run(args) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")

    optuna_module()  # the missing extra first
    prepared = prepare(args.controller, args.space, args.suite, args.objective, args.episodes, args.workers)
    # the study's storage is written as trials finish (a Ctrl-C keeps it); the report lands whole at the end
    finish_into = args.outputs.folder("--out", args.out)
    out = Path(args.out)
    try:
        result = tune(prepared, args.trials, out, storage=args.storage, engine=args.engine,
                      ray_address=args.ray_address, seed=args.seed, study_name=args.study,
                      progress=not args.no_progress, finish_into=finish_into)
    except (KeyboardInterrupt, Terminated) as exc:
        args.outputs.discard()
        signal = "SIGINT" if isinstance(exc, KeyboardInterrupt) else "SIGTERM"
        storage = args.storage or out / "study.journal"
        print(f"psvs-sim tune: interrupted ({signal}); the finished trials are kept in {storage} (the same command "
              "continues the study)", file=sys.stderr)
        return 130 if signal == "SIGINT" else 143
    best = result["best"]
    print(f"tune: {result['trials']} trials; best: trial {best['trial']}, {best['controller']}, objective "
          f"{best['objective']:.4f}; wrote {len(result['paths'])} files to {out}", file=sys.stderr)
    return 0
