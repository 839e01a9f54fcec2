"""``psvs-sim scenario``: list the bundled scenarios, print one, or write it to a file to edit."""

from __future__ import annotations

import argparse
import sys

from psvs_sim.fileio import to_json
from psvs_sim.scenario import bundled_names, load_scenario
from psvs_sim.scenario.model import SCHEMA, SCHEMA_VERSION, UNITS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    sub.add_parser("list", help="the bundled scenarios, one per line with its description")
    show = sub.add_parser("show", help="print a scenario (a bundled name or a file) as JSON")
    show.add_argument("scenario", help="a bundled scenario's name or a scenario file")
    show.add_argument("--save", metavar="FILE", help="also write it to FILE (schema psvs_sim.scenario v2)")


def run(args) -> int:
    if args.action == "list":
        for name in bundled_names():
            print(f"{name}: {load_scenario(name).description}")
        return 0
    save = args.outputs.file("--save", args.save) if args.save else None
    scenario = load_scenario(args.scenario)
    print(to_json({"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "units": UNITS, "scenario": scenario.to_dict()}),
          end="")
    if save is not None:
        scenario.save(save)
        print(f"scenario: wrote {args.save}", file=sys.stderr)
    return 0
