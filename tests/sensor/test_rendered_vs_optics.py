"""Rendered images against the exact optics: LED centroids, the Section VI-C overlap
experiment, and eq. 5's minimum distance of common view."""

import numpy as np
import pytest

from psvs_sim.optics.config import PSVSConfig
from psvs_sim.sensor.experiments import first_common_view_distance, led_residuals, overlap_experiment


@pytest.mark.parametrize("case", [2, 1])
def test_rendered_led_centroids_match_exact_projection(case):
    r = led_residuals(PSVSConfig(case=case), n_poses=50, seed=case)
    assert r["rendered_vs_exact"].shape == (2, 150)
    split = {k: f"max {v.max(axis=1).round(3).tolist()} rms {np.sqrt((v ** 2).mean(axis=1)).round(3).tolist()}" for k, v in r.items()}
    print(f"case {case} residuals (left, right) px:", split)
    assert r["rendered_vs_exact"].max() < 0.2
    # The split: rendering (rendered vs the pinhole the renderer draws) and the plate's
    # pinhole approximation (exactly zero for the reflected view, a pure translation).
    # Rendering: the LEDs' smooth glows, 8-bit rounding and, for a glow tilted by theta,
    # the perspective offset f (r/z)^2 tan(theta) (0.02 px at 400 mm and 20 deg); measured
    # max 0.049 px, rms 0.010 px.
    assert r["rendered_vs_pinhole"].max() < 0.06
    assert np.sqrt((r["rendered_vs_pinhole"] ** 2).mean()) < 0.015
    assert r["pinhole_vs_exact"][0].max() < 1e-9
    assert 0.02 < r["pinhole_vs_exact"][1].max() < r["config_pinhole_vs_exact"][1].max()


def test_overlap_thin_splitter_views_touch_at_every_distance():
    rows = overlap_experiment(PSVSConfig(baseline_m=0.098, plate_thickness_m=0.0))
    assert len(rows) == 8 and np.allclose(np.diff([r["distance_mm"] for r in rows]), 100)
    for r in rows:
        assert abs(r["gap_px"]) <= 1.0, r
        assert abs(r["gap_exact_px"]) < 1e-9


@pytest.mark.parametrize("case", [2, 1])
def test_overlap_default_plate_gap_follows_m_and_l(case):
    config = PSVSConfig(baseline_m=0.098, case=case)
    rows = overlap_experiment(config)
    print(f"case {case}:", [(r["distance_mm"], r["gap_px"], round(r["gap_exact_px"], 2)) for r in rows])
    # The plate shifts the right centre by (dx, dz) = plate_centre_shift_m (+ the mirror
    # offset in case 2): the facing edges then part by f * shift_x / (z + b/2 - shift_z)
    # pixels, a gap that shrinks with distance instead of the adjacency of a thin splitter.
    dx = config.centres_m["right"][0] - config.baseline_m / 2
    for r in rows:
        z = r["distance_mm"] / 1000 - config.centres_m["right"][2]
        assert r["gap_pinhole_px"] == pytest.approx(config.f_px * dx / z, rel=1e-9)
        assert abs(r["gap_px"] - r["gap_exact_px"]) <= 1.0
    gaps = [r["gap_exact_px"] for r in rows]
    assert all(g > 0 for g in gaps) and np.all(np.diff(gaps) < 0)


def test_eq5_minimum_distance_is_where_the_axis_enters_both_views():
    config = PSVSConfig(plate_thickness_m=0.0)
    got = first_common_view_distance(config)
    # Eq. 5 puts the sensor edge at W/2 px from the centre; the render samples pixel
    # centres, (W-1)/2 px: 0.4 mm later at b = 100 mm.
    assert got["both"] == pytest.approx(config.min_common_view_m, abs=1e-3)
    for view in ("left", "right"):
        assert got[view] == pytest.approx(got[f"{view}_predicted"], abs=5e-5)


def test_rendered_led_centroids_of_a_built_psvs_match_its_exact_projection():
    """The realistic PSVS (tilted mirrors: rotated virtual cameras; lens distortion and
    sensor tilt: the remap of each render). Against the pinhole the renderer draws plus
    the lens model the same bounds hold as for the drawing (max 0.06 px, rms 0.015 px;
    measured 0.041 / 0.013 px, against 0.035 / 0.010 px without the remap); the left view
    is exact as a pinhole with the lens (two reflections are a rigid motion)."""
    r = led_residuals(PSVSConfig.realistic(), n_poses=20, seed=1)
    print("built PSVS residuals (left, right) px:", {k: v.max(axis=1).round(3).tolist() for k, v in r.items()})
    assert r["rendered_vs_pinhole"].max() < 0.06
    assert np.sqrt((r["rendered_vs_pinhole"] ** 2).mean()) < 0.015
    assert r["pinhole_vs_exact"][0].max() < 1e-9
    assert r["rendered_vs_exact"].max() < 0.2
