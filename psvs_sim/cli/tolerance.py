"""``psvs-sim tolerance --out DIR``: what each build tolerance costs the PSVS measured with
its drawing (:mod:`psvs_sim.perception.tolerance`): the sensitivity of the target's depth,
lateral and orientation errors to every scalar tolerance at 500-1300 mm (first order, by
central differences of the exact model), each checked by a simulation of that tolerance
alone at its value in the preset, and the whole preset against the sum.

Writes ``tolerance.csv`` and ``tolerance.json`` (one row per tolerance and depth, plus a
``total`` row per depth) and ``tolerance.png`` (each tolerance's depth error at the
preset's value against depth, and the largest contributions at the farthest depth).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from psvs_sim.errors import InvalidInputError
from psvs_sim.fileio import atomic_write_csv, atomic_write_figure, write_json_document
from psvs_sim.optics import PSVSConfig
from psvs_sim.perception import tolerance as analysis  # called through the module: tests watch analysis.analyse

SCHEMA = "psvs_sim.tolerance"
SCHEMA_VERSION = 1


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (tolerance.csv, tolerance.json, tolerance.png)")
    p.add_argument("--config", metavar="FILE",
                   help="a PSVS configuration file whose tolerances are the preset (default PSVSConfig.realistic())")
    p.add_argument("--depths-mm", type=float, nargs="+", default=None, metavar="MM",
                   help="target depths in mm (default 500 700 900 1100 1300)")


def _plot(path, rows, depths_mm):
    names = list(dict.fromkeys(r["tolerance"] for r in rows if r["tolerance"] != "total"))
    far = max(depths_mm)
    at_far = {r["tolerance"]: r for r in rows if r["depth_mm"] == far}
    order = sorted(names, key=lambda n: -abs(at_far[n]["depth_first_order_mm"]))
    fig = Figure(figsize=(14, 5), layout="constrained")
    ax, bx = fig.subplots(1, 2)
    for n in order[:8]:
        sel = [r for r in rows if r["tolerance"] == n]
        ax.plot([r["depth_mm"] for r in sel], [r["depth_first_order_mm"] for r in sel], "o-", ms=3, label=n)
    total = [r for r in rows if r["tolerance"] == "total"]
    ax.plot([r["depth_mm"] for r in total], [r["depth_simulated_mm"] for r in total], "k-", lw=2, label="all (simulated)")
    ax.plot([r["depth_mm"] for r in total], [r["depth_first_order_mm"] for r in total], "k--", label="all (first order)")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel("target depth [mm]")
    ax.set_ylabel("depth error with the drawing's model [mm]")
    ax.set_title("the eight largest contributions at the preset's values")
    ax.legend(fontsize=7)
    y = np.arange(len(order))
    bx.barh(y, [abs(at_far[n]["depth_first_order_mm"]) for n in order], color="tab:blue", label="first order")
    bx.plot([abs(at_far[n]["depth_simulated_mm"]) for n in order], y, "k|", ms=12, label="simulated")
    bx.set_yticks(y, order, fontsize=7)
    bx.invert_yaxis()
    bx.set_xscale("symlog", linthresh=1e-3)
    bx.set_xlabel(f"|depth error| at {far:.0f} mm [mm]")
    bx.set_title("which tolerance matters")
    bx.legend(fontsize=7)
    atomic_write_figure(path, fig)


def run(args) -> int:
    preset = PSVSConfig.load(args.config) if args.config else PSVSConfig.realistic()
    if preset.is_ideal:
        raise InvalidInputError(f"{args.config}: every tolerance is zero, there is nothing to analyse (PSVSConfig.realistic() has some)")
    depths_m = analysis.DEPTHS_M if args.depths_mm is None else tuple(d / 1000 for d in args.depths_mm)
    bad = [d for d in depths_m if not preset.housing_front_m < d <= 5.0]
    if bad:
        raise InvalidInputError(f"--depths-mm must lie beyond the housing ({preset.housing_front_m * 1e3:.0f} mm) and within 5000 mm, "
                                f"got {[d * 1e3 for d in bad]}")
    out = args.outputs.folder("--out", args.out)
    print(f"tolerance: {len(depths_m)} depths, about 20 s a depth", file=sys.stderr)
    rows = analysis.analyse(preset, depths_m)
    header = list(rows[0])
    atomic_write_csv(out / "tolerance.csv", header, [["" if r[k] is None else r[k] for k in header] for r in rows])
    write_json_document(out / "tolerance.json", SCHEMA, SCHEMA_VERSION,
                        {"depth_mm": "mm", "*_mm": "mm", "*_deg": "deg", "*_per_unit": "per the row's unit",
                         "realistic_value": "the row's unit"},
                        {"preset": preset.tolerance_values(), "depths_mm": [d * 1e3 for d in depths_m], "rows": rows})
    _plot(out / "tolerance.png", rows, [d * 1e3 for d in depths_m])
    far = max(depths_m) * 1e3
    top = sorted((r for r in rows if r["depth_mm"] == far and r["tolerance"] != "total"), key=lambda r: -abs(r["depth_first_order_mm"]))
    for r in top[:5]:
        print(f"tolerance: at {far:.0f} mm {r['tolerance']} = {r['realistic_value']:g} {r['unit']}: depth error "
              f"{r['depth_first_order_mm']:+.3f} mm first order, {r['depth_simulated_mm']:+.3f} mm simulated", file=sys.stderr)
    final = Path(args.out)
    print(f"tolerance: wrote {final / 'tolerance.csv'}, {final / 'tolerance.json'}, {final / 'tolerance.png'}", file=sys.stderr)
    return 0
