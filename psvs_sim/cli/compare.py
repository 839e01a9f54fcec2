"""``psvs-sim compare --out DIR``: the PSVS versus a two-camera rig (the paper's Fig. 18), both
calibrated from their own simulated images, plus seed 002's focal-length fit and
shutter-offset experiment. See :mod:`psvs_sim.experiments.stereo.compare` for the files written."""

from __future__ import annotations

import argparse
import json

import numpy as np

from psvs_sim.calibration.zhang import MIN_VIEWS
from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.stereo import compare, fig18


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="output folder (created if missing)")
    parser.add_argument("--views", type=int, default=200, help="calibration views planned per sensor, reached by the arm (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the view plans and the sensor noise")
    parser.add_argument("--quick", action="store_true", help="every 300 mm instead of every 100 mm (a smoke run)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.add_argument("--psvs", choices=["drawing", "realistic"], default="drawing",
                        help="the PSVS as drawn (default) or as built with realistic tolerances, calibrated as built")


def run(args) -> int:
    if args.views < MIN_VIEWS:
        raise InvalidInputError(f"--views must be at least {MIN_VIEWS} (Zhang's method), got {args.views}")
    distances = fig18.DISTANCES_M[::3] if args.quick else fig18.DISTANCES_M
    out = args.outputs.folder("--out", args.out)
    result = compare.run(out, args.views, args.seed, distances, progress=not args.quiet, psvs=args.psvs)
    short = {"summary": {k: {q: round(v, 4) for q, v in s.items() if q.endswith("_pct")} for k, s in result["summary"].items()},
             "ratios": {k: round(v, 3) for k, v in result["ratios"].items()},
             "focal_fit": result["focal_fit"]}
    print(json.dumps(short, indent=2, default=lambda o: o.tolist() if isinstance(o, np.ndarray) else float(o)))
    return 0
