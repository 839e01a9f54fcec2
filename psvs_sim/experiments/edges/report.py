"""Files of one run: the pair CSV, the JSON summary and the PNG images.

``pairs.csv``: one row per corresponding pair: the pair's edge labels, the pixels of both
views and the disparity (px), the 3-D point in the camera frame (mm), and, when a ground
truth is given, the point's distance to it and its quantisation bound (mm).

``summary.json`` (schema ``psvs_sim.edges_summary`` version 1): the parameters, the
threshold used, one entry per initial edge with its status and message (never a pair
without one), and the accuracy figures against the ground truth.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from psvs_sim.experiments.edges.accuracy import outline_distance, quantisation_bound
from psvs_sim.experiments.edges.figures import correspondence_image, disparity_map_figure, selection_image
from psvs_sim.experiments.edges.pipeline import EdgeRun
from psvs_sim.experiments.edges.stage2 import PAIR_COLUMNS
from psvs_sim.fileio import atomic_write_csv, atomic_write_figure, atomic_write_png, write_json_document
from psvs_sim.optics.config import PSVSConfig

SCHEMA = "psvs_sim.edges_summary"
SCHEMA_VERSION = 1
UNITS = {"pixels": "px", "points": "mm", "errors": "mm", "runtime": "ms"}


@dataclasses.dataclass(frozen=True)
class GroundTruth:
    """Closed 3-D outlines (camera frame, metres) of the scene's objects, by name."""

    names: tuple[str, ...]
    outlines_cam: tuple[np.ndarray, ...]


def accuracy(run: EdgeRun, config: PSVSConfig, truth: GroundTruth) -> dict:
    """Per-edge and overall error against the ground truth and the quantisation bound (mm);
    ``point_errors_m`` and ``point_bounds_m`` hold the per-point values of each edge (m)."""
    per_edge = []
    errs, bounds = [], []
    for m, P in zip(run.matches, run.points_cam):
        e, which = outline_distance(P, truth.outlines_cam)
        b = quantisation_bound(config, P)
        errs.append(e)
        bounds.append(b)
        if not len(P):
            per_edge.append(None)
            continue
        per_edge.append({
            "mean_error_mm": 1e3 * float(e.mean()),
            "max_error_mm": 1e3 * float(e.max()),
            "mean_bound_mm": 1e3 * float(b.mean()),
            "objects": sorted({truth.names[k] for k in which}),
        })
    overall = {}
    e, b = (np.concatenate(errs), np.concatenate(bounds)) if errs else (np.zeros(0), np.zeros(0))
    if len(e):
        overall = {
            "mean_error_mm": 1e3 * float(e.mean()),
            "max_error_mm": 1e3 * float(e.max()),
            "mean_bound_mm": 1e3 * float(b.mean()),
            "error_over_bound": float(e.mean() / b.mean()),
        }
    return {"per_edge": per_edge, "overall": overall, "point_errors_m": errs, "point_bounds_m": bounds}


def write_outputs(out_dir, run: EdgeRun, config: PSVSConfig, image: np.ndarray, info: dict,
                  truth: GroundTruth | None = None, max_lines: int = 100) -> dict:
    """Write the PNGs, ``pairs.csv`` and ``summary.json`` into ``out_dir``; returns the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_png(out / "complex.png", np.asarray(image, np.uint8))
    atomic_write_png(out / "edges.png", (run.edge_image.binary * 255).astype(np.uint8))
    atomic_write_png(out / "selected.png", selection_image(run))
    atomic_write_png(out / "correspondence.png", correspondence_image(run, max_lines))
    atomic_write_figure(out / "disparity_map.png", disparity_map_figure(run, info.get("scene", "disparity map")))
    acc = accuracy(run, config, truth) if truth is not None else None
    header = ["edge_left", "edge_right", *PAIR_COLUMNS, "x_mm", "y_mm", "z_mm"]
    if acc is not None:
        header += ["error_mm", "bound_mm"]
    rows = []
    for k, (m, P) in enumerate(zip(run.matches, run.points_cam)):
        extra = [1e3 * acc["point_errors_m"][k], 1e3 * acc["point_bounds_m"][k]] if acc is not None else []
        for i in range(len(P)):
            rows.append([m.left, m.right, *m.pairs[i].tolist(), *(1e3 * P[i]).tolist(), *(x[i] for x in extra)])
    atomic_write_csv(out / "pairs.csv", header, rows)
    edges = []
    for k, m in enumerate(run.matches):
        entry = {
            "edge_left": m.left,
            "edge_right": m.right,
            "status": m.status,
            "message": m.stage1.message,
            "distance_px": m.stage1.distance_px,
            "selected_points": len(m.stage1.selected),
            "seeds": len(m.stage1.seeds),
            "pairs": len(m.pairs),
            "unmatched_points": m.unmatched_points,
            "left_pixels": int(run.edges.count[m.left]),
            "right_pixels": int(m.stage1.mask.sum()) if m.stage1.mask is not None else 0,
        }
        if acc is not None and acc["per_edge"][k] is not None:
            entry.update(acc["per_edge"][k])
        edges.append(entry)
    statuses = [m.status for m in run.matches]
    summary = {
        **info,
        "threshold": run.edge_image.threshold,
        "edge_count": run.edges.n,
        "status_counts": {s: statuses.count(s) for s in sorted(set(statuses))},
        "pairs_total": int(sum(len(m.pairs) for m in run.matches)),
        "edges": edges,
        "accuracy": acc["overall"] if acc is not None else None,
    }
    write_json_document(out / "summary.json", SCHEMA, SCHEMA_VERSION, UNITS, summary)
    return summary
