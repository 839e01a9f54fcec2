"""``psvs-sim bench``: run the benchmark areas and print their figures as JSON."""

from __future__ import annotations

import importlib
import sys

from psvs_sim.benchmarks import AREAS
from psvs_sim.fileio import to_json


def add_arguments(p) -> None:
    p.add_argument("--json", action="store_true", help="print only the JSON figures (default prints them too)")
    p.add_argument("--only", action="append", choices=sorted(AREAS), help="run only this area (repeatable)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (for smoke tests; figures are noisier)")


def run(args) -> int:
    figures: dict = {}
    for area in args.only or list(AREAS):
        if not args.json:
            print(f"bench: {area} ...", file=sys.stderr)
        figures.update(importlib.import_module(f"psvs_sim.benchmarks.{AREAS[area]}").run(quick=args.quick))
    print(to_json(figures), end="")
    return 0
