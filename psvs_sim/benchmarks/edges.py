"""Benchmark of the edge correspondence algorithm: one 640x480 complex image of the pliers
scene, automatic procedure, 5 selected points and 500 desired pairs (the paper's Figs. 8-9
settings), from the grey image to the 3-D points."""

from __future__ import annotations

import time

import numpy as np

from psvs_sim.experiments.edges.params import CorrespondenceParams
from psvs_sim.experiments.edges.pipeline import run_edges
from psvs_sim.experiments.edges.preprocess import RECIPES, preprocess
from psvs_sim.experiments.edges.scenes import make_scene, render_scene


def run(quick: bool) -> dict:
    scene = make_scene("pliers")
    image = render_scene(scene).image
    corr = CorrespondenceParams(selected_points=5, pairs=500)
    prep = RECIPES["pliers"]
    reps = 3 if quick else 25
    total, pre = [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        result = run_edges(image, scene.config, corr, prep)
        t1 = time.perf_counter()
        preprocess(image, prep)
        t2 = time.perf_counter()
        total.append(t1 - t0)
        pre.append(t2 - t1)
    return {
        "edges_pliers_ms": 1e3 * float(np.median(total)),
        "edges_pliers_preprocess_ms": 1e3 * float(np.median(pre)),
        "edges_pliers_pairs": int(sum(len(m.pairs) for m in result.matches)),
        "edges_image_width_px": int(image.shape[1]),
        "edges_image_height_px": int(image.shape[0]),
    }
