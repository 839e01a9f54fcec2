"""``psvs-sim evaluate``: score controllers on a suite of seeded episodes (episodes.csv,
summary.json, report.md, plots); see :mod:`psvs_sim.evaluation.run`. ``psvs-sim serve
--suite`` runs the same evaluation for a remote controller (:func:`score`)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from psvs_sim.cli.outputs import Terminated
from psvs_sim.evaluation.ports import RemoteControllers, STEP_TIMEOUT_S
from psvs_sim.evaluation.run import evaluate


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controller", action="append", required=True, metavar="SPEC",
                        help="a controller spec (repeatable): pbvs[:gain=G], pbvs-adaptive[:...], "
                             "ibvs[:gain=G,interaction=current|desired|mean], module:attr, sb3:PATH.zip[:...], "
                             "tcp://HOST:PORT (a controller in another process, a psvs_sim.remote client; "
                             "port 0: a free port, printed on stderr)")
    parser.add_argument("--suite", required=True,
                        help="a bundled suite (default, quick) or a suite file (schema psvs_sim.suite v1)")
    parser.add_argument("--out", required=True, help="output folder (created if missing)")
    parser.add_argument("--episodes", type=int, default=None,
                        help="seeded episodes per variation (default: the suite's episodes_per_variation)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (local engine) or CPUs of a local Ray (default: the CPU count; "
                             "1 with a tcp:// controller, which needs it)")
    parser.add_argument("--engine", choices=("local", "ray"), default="local",
                        help="local: worker processes on this machine (default); ray: Ray tasks "
                             '(pip install -e ".[scale]")')
    parser.add_argument("--ray-address", default=None,
                        help="a Ray cluster to run on (e.g. auto, or ray://HEAD:10001); default a local Ray")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out: only the episodes its episodes.csv does not hold yet")
    parser.add_argument("--token", default=None,
                        help="tcp:// controllers: a secret their hello must give (needed on another address "
                             "than the loopback)")
    parser.add_argument("--step-timeout-s", type=float, default=STEP_TIMEOUT_S,
                        help="tcp:// controllers: the longest a controller may take to answer a step or to ask "
                             f"for its next episode (default {STEP_TIMEOUT_S:g} s)")
    parser.add_argument("--connect-timeout-s", type=float, default=None,
                        help="tcp:// controllers: the longest to wait for a controller to connect, at the start "
                             "or after one left (default: until Ctrl-C)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run(args) -> int:
    remote = RemoteControllers(token=args.token, step_timeout_s=args.step_timeout_s,
                               connect_timeout_s=args.connect_timeout_s)
    return score(args, args.controller, remote, episodes=args.episodes, workers=args.workers,
                 engine=args.engine, ray_address=args.ray_address, resume=args.resume,
                 progress=not args.no_progress)


def score(args, controllers: list[str], remote, **options) -> int:
    """The evaluation of ``controllers`` on ``args.suite`` into ``args.out`` for the command
    ``args.command``, with its outputs and its Ctrl-C handling; ``remote``: the options of
    the tcp:// controllers' ports; ``options``: more arguments of ``evaluate``."""
    os.environ.setdefault("MUJOCO_GL", "egl")

    # episodes.csv and the run's record go straight into --out (a Ctrl-C keeps what is done);
    # the end products are staged and land together when the command finishes
    finish_into = args.outputs.folder("--out", args.out)
    out = Path(args.out)
    try:
        result = evaluate(args.suite, controllers, out, finish_into=finish_into, remote=remote, **options)
    except (KeyboardInterrupt, Terminated) as exc:
        args.outputs.discard()
        signal = "SIGINT" if isinstance(exc, KeyboardInterrupt) else "SIGTERM"
        csv = out / "episodes.csv"
        kept = f"; the finished episodes are kept in {csv} (--resume continues the run)" if csv.exists() \
            else " before the first episode; nothing written"
        print(f"psvs-sim {args.command}: interrupted ({signal}){kept}", file=sys.stderr)
        return 130 if signal == "SIGINT" else 143
    print(f"{args.command}: {result['episodes']} episodes; wrote {len(result['paths'])} files to {out} "
          f"(report: {out / 'report.md'})", file=sys.stderr)
    return 0
