"""``psvs-sim teach``: teaching by showing -- an operator drives the TOB along a shape, the arm follows, the path is recorded."""

from __future__ import annotations

import argparse
import sys

from psvs_sim.fileio import to_json
from psvs_sim.scenario import load_scenario
from psvs_sim.teach.shapes import load_points_csv
from psvs_sim.teach.teach import figure_path, teach_to_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="path file to write (JSON); its figure goes beside it as .png")
    parser.add_argument("--shape", choices=("trapezium", "circle", "curve"), default="trapezium",
                        help="trapezium: the Fig. 17 piece's edges (default); circle: r = 150 mm; curve: 3-D saddle loop")
    parser.add_argument("--points", default=None,
                        help="your own path instead of --shape: a CSV with header x_mm,y_mm,z_mm, offsets (mm, base axes) "
                             "from the pin tip at the servo goal")
    parser.add_argument("--smooth", action="store_true", help="with --points: a C2 spline through the points (default: straight segments)")
    parser.add_argument("--closed", action="store_true", help="with --points: return to the start")
    parser.add_argument("--seed", type=int, default=0, help="seed of the operator's motion and the sensor noise")
    parser.add_argument("--scenario", default="paradigm2",
                        help="a bundled scenario or a scenario file: robot, PSVS, goal, timing, sensor (default paradigm2)")
    parser.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                        help="default sensor noise (--no-noise: exact centroids / noise-free images; default: the scenario's)")
    parser.add_argument("--mode", choices=("fast", "image"), default=None,
                        help="fast: exact LED projection + centroid noise; image: rendered complex images (default: the "
                             "scenario's)")
    parser.add_argument("--feedforward", action=argparse.BooleanOptionalAction, default=True,
                        help="add the TOB's estimated velocity to the PBVS twist (default on)")


def run(args) -> int:
    out = args.outputs.file("--out", args.out)
    args.outputs.file("the figure of --out", figure_path(args.out))
    shape = args.shape if args.points is None else load_points_csv(args.points, smooth=args.smooth, closed=args.closed)
    sensor = {k: v for k, v in (("mode", args.mode), ("noise", args.noise)) if v is not None}
    scenario = load_scenario(args.scenario, **({"sensor": sensor} if sensor else {}))
    summary, written = teach_to_file(out, shape, seed=args.seed, feedforward=args.feedforward, scenario=scenario)
    for name, path in written.items():
        print(f"teach: wrote {args.outputs.final(path)}", file=sys.stderr)
    print(to_json(summary), end="")
    return 0
