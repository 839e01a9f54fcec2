"""The ``psvs-sim`` command. Each subcommand lives in its own module ``psvs_sim.cli.<name>``
with ``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only when
their subcommand runs, so ``psvs-sim info`` never pays for the renderer."""

from __future__ import annotations

import argparse
import importlib
import sys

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
    "scenario": ("scenario", "the bundled scenarios: list them, print one, save one to edit"),
    "bench": ("bench", "benchmarks, printed as JSON"),
    "compare": ("compare", "PSVS vs two-camera rig (Fig. 18), calibration, seed 002's focal fit and shutter offset"),
    "calibrate-lut": ("calibrate_lut", "seed 001: model-free look-up-table calibration of the prism sensor or the PSVS (tables, depth errors, Fig. 4.1)"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="psvs-sim",
        description="psvs_sim: robot-in-the-loop simulator of the pseudostereo-vision system (PSVS).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        _load(module).add_arguments(p)
    return parser


def _load(module: str):
    return importlib.import_module(f"psvs_sim.cli.{module}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(_load(args._module).run(args) or 0)
    except PsvsSimError as exc:
        print(f"psvs-sim {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
