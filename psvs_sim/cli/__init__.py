"""The ``psvs-sim`` command. Each subcommand lives in its own module ``psvs_sim.cli.<name>``
with ``add_arguments(parser)`` and ``run(args) -> int``, its imports at its top. A command
line imports the module of its command only (:func:`parse_args`; the list of commands and
their one-line help are in :data:`SUBCOMMANDS`), so ``psvs-sim --help`` and ``psvs-sim info``
never pay for the renderer, the kernels or the experiments."""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from psvs_sim.cli.outputs import Outputs, Terminated, raise_on_sigterm
from psvs_sim.errors import PsvsSimError

# subcommand -> (module, one-line help)
SUBCOMMANDS = {
    "info": ("info", "robot, reach, joint limits, model files and library versions"),
    "demo": ("demo", "the main job on the default scene: servo, teach, replay and a report"),
    "servo": ("servo", "paradigm 1: PBVS from the paper's initial to its final state (Figs. 14-16)"),
    "edges": ("edges", "the paper's edge correspondence algorithm on a rendered scene (Section V, Figs. 8-10)"),
    "teach": ("teach", "teaching by showing: the operator drives the TOB along a shape, the path is recorded"),
    "replay": ("replay", "replay a taught path in real time: tracked.csv, replay.json, fig17.png"),
    "accuracy": ("accuracy", "the measurement-accuracy experiment (Section VI-D, Table I, Fig. 13): circle pattern, 16 depths"),
    "locate": ("locate", "perception alone on a complex image: LEDs, pairs, 3-D points, TOB pose (JSON)"),
    "render": ("render", "one complex image of the LED target with its two views and ground truth (render.json)"),
    "evaluate": ("evaluate", "score controllers on a suite of seeded episodes: episodes.csv, summary.json, report.md, plots"),
    "tune": ("tune", "search a controller's parameters with Optuna (or Ray Tune) over a suite: best.json, trials.csv, plots"),
    "train": ("train", "learn a controller with Stable-Baselines3 (PPO, SAC) on the Servo or Track task: model.zip, curve"),
    "scenario": ("scenario", "the bundled scenarios: list them, print one, save one to edit"),
    "serve": ("serve", "the robot server: an outside controller drives the arm over TCP (protocol psvs_sim.remote v1)"),
    "bench": ("bench", "benchmarks, printed as JSON"),
    "compile": ("compile", "compile the per-frame kernels ahead (once per install), so that the first run starts at once"),
    "compare": ("compare", "PSVS vs two-camera rig (Fig. 18), calibration, seed 002's focal fit and shutter offset"),
    "tolerance": ("tolerance", "what each build tolerance costs the PSVS measured with its drawing: sensitivities at 500-1300 mm (table, plot)"),
    "calibrate-lut": ("calibrate_lut", "seed 001: model-free look-up-table calibration of the prism sensor or the PSVS (tables, depth errors, Fig. 4.1)"),
}


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The parser of every subcommand; ``commands``: the names whose options it reads (their
    modules are imported), default all of them."""
    parser = argparse.ArgumentParser(
        prog="psvs-sim",
        description="psvs_sim: robot-in-the-loop simulator of the pseudostereo-vision system (PSVS).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        if commands is None or name in commands:
            _load(module).add_arguments(p)
    return parser


def _load(module: str):
    return importlib.import_module(f"psvs_sim.cli.{module}")


# A value that starts with a minus and holds a comma, like ``--tob-pose -25,10,720,-6,5,-12``:
# argparse reads it as an option (its negative-number rule knows single numbers only).
_NEGATIVE_LIST = re.compile(r"^-[0-9.][^,]*,")


def join_negative_values(argv: list[str]) -> list[str]:
    """``["--opt", "-1,2"]`` -> ``["--opt=-1,2"]`` for every long option followed by such a value."""
    out: list[str] = []
    for token in argv:
        if out and _NEGATIVE_LIST.match(token) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The parsed command line (argparse exits 2 with its usage line on bad syntax); only the
    named command's module is imported (the top-level parser has no options but ``-h``, so the
    command is the first word that is not an option)."""
    argv = join_negative_values(sys.argv[1:] if argv is None else list(argv))
    command = next((token for token in argv if not token.startswith("-")), None)
    return build_parser(commands=(command,)).parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    raise_on_sigterm()
    args.outputs = Outputs(args.command)
    name = f"psvs-sim {args.command}"
    try:
        code = int(_load(args._module).run(args) or 0)
        args.outputs.commit()
        return code
    except PsvsSimError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted (SIGINT); unfinished outputs removed", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{name}: terminated (SIGTERM); unfinished outputs removed", file=sys.stderr)
        return 143
    finally:
        args.outputs.discard()


if __name__ == "__main__":
    sys.exit(main())
