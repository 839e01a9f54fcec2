"""Segments, the working-range helpers and the images, against hand-made truths."""

import cv2
import numpy as np
import pytest

from psvs_sim.experiments.edges.labels import label_edges
from psvs_sim.experiments.edges.params import disparity_range_for, epipolar_band_for
from psvs_sim.experiments.edges.preprocess import thin
from psvs_sim.experiments.edges.segments import split_at_corners, split_at_junctions
from psvs_sim.errors import InvalidInputError
from psvs_sim.optics.config import PSVSConfig


def test_a_drawn_cross_splits_into_its_four_arms():
    img = np.zeros((60, 60), np.uint8)
    cv2.line(img, (5, 30), (55, 30), 1)
    cv2.line(img, (30, 5), (30, 55), 1)
    lines = thin(img.astype(bool))
    assert label_edges(lines).n == 1
    arms = label_edges(split_at_junctions(lines), min_pixels=3)
    assert arms.n == 4 and np.all(arms.count[1:] >= 20)


def test_a_drawn_square_outline_splits_into_its_four_sides():
    img = np.zeros((80, 80), np.uint8)
    cv2.rectangle(img, (10, 10), (69, 69), 1)
    sides = label_edges(split_at_corners(img.astype(bool)), min_pixels=3)
    assert sides.n == 4
    assert sorted(sides.count[1:]) == pytest.approx([57] * 4, abs=2)  # 60-pixel sides minus the cut corners
    circle = np.zeros((80, 80), np.uint8)
    cv2.circle(circle, (40, 40), 30, 1)
    assert label_edges(split_at_corners(circle.astype(bool))).n == 1  # a smooth curve has no corner


def test_epipolar_band_is_the_vertical_disparity_of_eq16():
    assert epipolar_band_for(PSVSConfig(case=2)) == 0  # both centres at Z = -b/2: same rows
    cfg = PSVSConfig(case=1)
    z = 0.4
    o1z, o2z = cfg.centres_m["left"][2], cfg.centres_m["right"][2]
    y = (cfg.height_px / 2) * (z - o1z) / cfg.f_px  # the image's top row in the left view
    vd = cfg.f_px * y / (z - o1z) - cfg.f_px * y / (z - o2z)  # eq. 16 by hand
    assert epipolar_band_for(cfg, z) == int(np.ceil(abs(vd))) >= 1


def test_disparity_range_is_f_b_over_depth_from_the_virtual_centres():
    cfg = PSVSConfig()
    lo, hi = disparity_range_for(cfg, 0.5, 2.0)
    d = lambda z: cfg.f_px * cfg.effective_baseline_m / (z + cfg.baseline_m / 2)  # noqa: E731
    assert lo == int(np.floor(d(2.0))) - 1 and hi == int(np.ceil(d(0.5))) + 1
    with pytest.raises(InvalidInputError, match="z_max_m > z_min_m"):
        disparity_range_for(cfg, 2.0, 0.5)


def test_the_algorithm_never_imports_mujoco():
    import subprocess
    import sys

    code = ("import sys, psvs_sim.experiments.edges.report, psvs_sim.experiments.edges.pipeline, psvs_sim.experiments.edges.segments; "
            "sys.exit(1 if 'mujoco' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
