"""``psvs-sim replay``: the arm follows a taught path in real time (28 ms cycle): tracked.csv, replay.json, fig17.png."""

from __future__ import annotations

import argparse
import sys

from psvs_sim.fileio import to_json
from psvs_sim.scenario import load_scenario
from psvs_sim.teach.replay_report import replay_file
from psvs_sim.validation import in_range, positive


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="taught-path file (JSON, from psvs-sim teach or your own)")
    parser.add_argument("--out", required=True, help="output directory (created if missing)")
    parser.add_argument("--scenario", default=None,
                        help="a bundled scenario or a scenario file whose robot and mounted PSVS replay the path "
                             "(default: the path file's)")
    parser.add_argument("--speed", type=float, default=1.0, help="speed factor in [0.1, 10] (2 = twice as fast; default 1)")
    parser.add_argument("--tool", choices=("taught", "pin"), default="taught",
                        help="taught: repeat the taught motion (default); pin: a straight tool whose tip follows the pin tip")
    parser.add_argument("--tool-length-mm", type=float, default=400.0, help="length of the pin tool along flange z (default 400; shorter tools cannot reach down to the piece)")


def run(args) -> int:
    speed = in_range(args.speed, "--speed", 0.1, 10.0)
    tool_length_m = positive(args.tool_length_mm, "--tool-length-mm") / 1000.0
    out = args.outputs.folder("--out", args.out)
    scenario = None if args.scenario is None else load_scenario(args.scenario)
    summary, written = replay_file(args.path, out, speed=speed, tool=args.tool, tool_length_m=tool_length_m,
                                   scenario=scenario)
    for path in written.values():
        print(f"replay: wrote {args.outputs.final(path)}", file=sys.stderr)
    print(to_json(summary), end="")
    return 0
