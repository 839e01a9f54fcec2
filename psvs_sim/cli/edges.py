"""``psvs-sim edges``: run the paper's two-stage edge correspondence algorithm (Section V) on
a complex image -- a scene rendered by the simulated PSVS, or a complex image file of a real
one with its configuration -- and write the images, the pairs CSV and the JSON summary."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import cv2

from psvs_sim.errors import FileFormatError
from psvs_sim.experiments.edges.params import CorrespondenceParams
from psvs_sim.experiments.edges.pipeline import run_edges
from psvs_sim.experiments.edges.preprocess import RECIPES
from psvs_sim.experiments.edges.report import GroundTruth, write_outputs
from psvs_sim.experiments.edges.scenes import make_scene, render_scene
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.sensor.effects import SensorEffects


def _pixel(text: str):
    try:
        u, v = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected U,V in pixels, got {text!r}") from None
    return (u, v)


def add_arguments(p) -> None:
    p.add_argument("--scene", choices=("pliers", "cluttered"), default="pliers",
                   help="rendered test scene, with its ground truth (default pliers)")
    p.add_argument("--image", help="run on this complex image file (PNG/JPEG, grey or colour) instead of a rendered scene")
    p.add_argument("--config", help="with --image: the PSVS configuration file (psvs_sim.psvs_config JSON); default PSVSConfig()")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--points", type=int, default=5, help="selected pixels per initial edge, stage 1 (2..100; default 5)")
    p.add_argument("--pairs", type=int, default=500, help="corresponding pairs per pair of edges, stage 2 (3..1000; default 500)")
    p.add_argument("--deviation", type=int, default=2, help="permitted deviation of the row limits, criterion 1 (px; default 2)")
    p.add_argument("--excess", type=float, default=25.0, help="permitted extra pixels of a candidate, criterion 2 (%%; default 25)")
    p.add_argument("--select", type=_pixel, action="append", metavar="U,V",
                   help="semi-automatic: a pixel of a left-view edge (repeatable); default: automatic")
    p.add_argument("--recipe", choices=("pliers", "cluttered"),
                   help="pre-processing recipe of the paper's experiment (default: the scene's; pliers for --image)")
    p.add_argument("--threshold", type=float, help="binary threshold (default: the recipe's; Otsu for pliers)")
    p.add_argument("--segments", action="store_true",
                   help="cut edges at crossings and corners first, so that segments of overlapping views can be matched "
                        "(use with a larger --deviation, e.g. 15)")
    p.add_argument("--range-mm", type=float, nargs=2, default=(400.0, 3000.0), metavar=("Z_MIN", "Z_MAX"),
                   help="working range of depths, sets the searched disparities (mm; default 400 3000)")
    p.add_argument("--lines", type=int, default=100, help="lines drawn per pair of edges in correspondence.png (default 100)")
    p.add_argument("--case", type=int, choices=(1, 2), default=2,
                   help="rendered scenes: PSVS construction case (1: the vertical disparity of eq. 16; default 2)")
    p.add_argument("--noiseless", action="store_true", help="rendered scenes: no sensor effects")
    p.add_argument("--seed", type=int, default=0, help="rendered scenes: seed of the sensor effects (default 0)")


def _read_image(path):
    if not Path(path).is_file():
        raise FileFormatError(f"{path}: no such file")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise FileFormatError(f"{path}: not a readable image file")
    return img


def run(args) -> int:
    out = args.outputs.folder("--out", args.out)
    corr = CorrespondenceParams(selected_points=args.points, pairs=args.pairs, row_deviation_px=args.deviation,
                                pixel_excess_pct=args.excess)
    recipe = args.recipe or ("pliers" if args.image else args.scene)
    prep = RECIPES[recipe]
    if args.threshold is not None:
        prep = dataclasses.replace(prep, threshold=args.threshold)
    if args.segments:
        prep = dataclasses.replace(prep, segments=True)
    info = {"recipe": recipe, "working_range_mm": list(args.range_mm)}
    if args.image:
        config = PSVSConfig.load(args.config) if args.config else PSVSConfig()
        image, truth = _read_image(args.image), None
        info.update(source="image", image=str(args.image), config=args.config)
    else:
        scene = make_scene(args.scene, PSVSConfig(case=args.case))
        config = scene.config
        print(f"edges: rendering the {args.scene} scene", file=sys.stderr)
        effects = SensorEffects.noiseless() if args.noiseless else SensorEffects()
        image = render_scene(scene, effects, seed=args.seed).image
        truth = GroundTruth(tuple(o.name for o in scene.objects), tuple(scene.outlines_cam()))
        info.update(source="rendered", scene=args.scene, psvs_case=args.case,
                    sensor_effects="none" if args.noiseless else effects.to_dict())
    t0 = time.perf_counter()
    result = run_edges(image, config, corr, prep, selected_pixels=args.select,
                       working_range_m=(args.range_mm[0] / 1e3, args.range_mm[1] / 1e3))
    runtime_ms = 1e3 * (time.perf_counter() - t0)
    info.update(
        mode="semi-automatic" if args.select else "automatic",
        selected_pixels=[list(p) for p in args.select] if args.select else None,
        preprocess=dataclasses.asdict(prep),
        correspondence=dataclasses.asdict(result.params),
        runtime_ms=runtime_ms,
    )
    summary = write_outputs(out, result, config, image, info, truth, args.lines)
    for e in summary["edges"]:
        acc = f", mean error {e['mean_error_mm']:.2f} mm (bound {e['mean_bound_mm']:.2f} mm)" if "mean_error_mm" in e else ""
        print(f"edge {e['edge_left']}: {e['status']}: {e['pairs']} pairs{acc}; {e['message']}", file=sys.stderr)
    acc = summary["accuracy"]
    if acc:
        print(f"edges: mean 3-D error {acc['mean_error_mm']:.3f} mm, quantisation bound {acc['mean_bound_mm']:.3f} mm "
              f"(ratio {acc['error_over_bound']:.2f})", file=sys.stderr)
    print(f"edges: {summary['pairs_total']} pairs in {runtime_ms:.1f} ms; wrote {args.out}", file=sys.stderr)
    return 0
