"""``psvs-sim calibrate-lut``: the thesis' model-free look-up-table calibration (seed 001)."""

from __future__ import annotations

import argparse
import json
import sys

from psvs_sim.experiments.lut.prism import run as run_prism
from psvs_sim.experiments.lut.psvs import run as run_psvs
from psvs_sim.experiments.prism.board import CircleGridBoard
from psvs_sim.experiments.prism.spectra import Illumination
from psvs_sim.experiments.prism.trace import PrismConfig
from psvs_sim.validation import int_in_range


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sensor", choices=["prism", "psvs"], default="prism",
                        help="prism: the biprism sensor under red/green/blue LEDs; psvs: the PSVS's two views")
    parser.add_argument("--out", required=True, help="output folder (tables.npz, lut.json, fig4_1.png, images)")
    parser.add_argument("--width", type=int, default=960, help="prism sensor width px (default 960)")
    parser.add_argument("--height", type=int, default=720, help="prism sensor height px (default 720)")
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    parser.add_argument("--prism-offset-mm", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "Z"),
                        help="prism: misplacement of the prism in the camera frame (mm)")
    parser.add_argument("--prism-tilt-deg", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("THX", "THY", "THZ"),
                        help="prism: misalignment of the prism (deg, R = Rz Ry Rx)")
    parser.add_argument("--led-nm", type=float, nargs=3, default=(630.0, 530.0, 465.0), metavar=("RED", "GREEN", "BLUE"),
                        help="prism: peak wavelengths of the red, green and blue LEDs (nm)")
    parser.add_argument("--spacing-mm", type=float, default=None, help="prism: circle spacing of the board (default 20)")
    parser.add_argument("--diameter-mm", type=float, default=None, help="prism: circle diameter (default 12)")
    parser.add_argument("--mark-mm", type=float, default=None, help="prism: diameter of the reference mark (default 5)")
    parser.add_argument("--no-edges", action="store_true", help="prism: skip the edge-width (dispersion) measurement")


def run(args) -> int:
    seed = int_in_range(args.seed, "--seed", 0, 2**31 - 1)
    out = args.outputs.folder("--out", args.out)
    if args.sensor == "psvs":
        doc = run_psvs(out, seed=seed)
        print(f"calibrate-lut: wrote {args.out}/tables.npz, lut.json, fig4_1.png", file=sys.stderr)
        print(json.dumps({"depth_errors_between_planes": doc["depth_errors_between_planes"], "flagged": doc["flagged"]}, indent=2))
        return 0

    w = int_in_range(args.width, "--width", 64, 4096)
    h = int_in_range(args.height, "--height", 48, 4096)
    prism = PrismConfig(offset_m=tuple(v / 1e3 for v in args.prism_offset_mm), tilt_deg=tuple(args.prism_tilt_deg))
    board = None
    if any(v is not None for v in (args.spacing_mm, args.diameter_mm, args.mark_mm)):
        s = 20.0 if args.spacing_mm is None else args.spacing_mm
        # the same board area as the default (25 x 37 circles of 20 mm), odd counts
        cols, rows = 2 * int(round(240 / s)) + 1, 2 * int(round(360 / s)) + 1
        board = CircleGridBoard(cols=cols, rows=rows, spacing_m=s / 1e3,
                                diameter_m=(12.0 if args.diameter_mm is None else args.diameter_mm) / 1e3,
                                mark_diameter_m=(5.0 if args.mark_mm is None else args.mark_mm) / 1e3)

    peaks = dict(zip(("red", "green", "blue"), args.led_nm))
    for band, nm in peaks.items():
        Illumination.band(band, nm)  # ConfigError for a peak outside 400-700 nm
    doc = run_prism(out, w, h, seed=seed, with_edges=not args.no_edges, prism=prism, board=board, peaks_nm=peaks)
    print(f"calibrate-lut: wrote {args.out}/tables.npz, lut.json, fig4_1.png and the images", file=sys.stderr)
    print(json.dumps({"depth_errors": doc["depth_errors"], "averaging_helps": doc["averaging_helps"],
                      "edge_widths": doc.get("edge_widths")}, indent=2))
    return 0
