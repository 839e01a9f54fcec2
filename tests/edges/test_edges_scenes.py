"""The rendered scenes: their ground truth, and the must-show figures of the algorithm on them."""

import numpy as np
import pytest
from matplotlib.path import Path

from psvs_sim.experiments.edges.accuracy import outline_distance, quantisation_bound
from psvs_sim.experiments.edges.params import CorrespondenceParams
from psvs_sim.experiments.edges.pipeline import run_edges
from psvs_sim.experiments.edges.preprocess import RECIPES
from psvs_sim.experiments.edges.scenes import make_scene, pliers_polygon, render_scene, triangulate
from psvs_sim.experiments.edges.stage1 import MATCHED, VIEWS_INTERSECT
from psvs_sim.errors import InvalidInputError
from psvs_sim.optics.projection import project_pinhole


@pytest.fixture(scope="module")
def pliers():
    scene = make_scene("pliers")
    return scene, render_scene(scene)


@pytest.fixture(scope="module")
def cluttered():
    scene = make_scene("cluttered")
    return scene, render_scene(scene)


def _shoelace(p):
    return 0.5 * abs(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def test_ear_clipping_tiles_the_polygon():
    poly = pliers_polygon()
    tris = triangulate(poly)
    assert len(tris) == len(poly) - 2
    area = sum(_shoelace(poly[t]) for t in tris)
    assert area == pytest.approx(_shoelace(poly), rel=1e-12)
    with pytest.raises(InvalidInputError, match="not simple"):
        triangulate(np.array([[0, 0], [1, 1], [1, 0], [0, 1.0]]))  # a bow tie


def test_rendered_views_are_the_projected_ground_truth(pliers):
    scene, rendered = pliers
    cfg = scene.config
    proj = project_pinhole(cfg, scene.outlines_cam()[0])
    uu, vv = np.meshgrid(np.arange(cfg.width_px), np.arange(cfg.height_px))
    centres = np.stack([uu.ravel(), vv.ravel()], axis=1)
    for k, view in enumerate((rendered.left, rendered.right)):
        truth = Path(proj.uv[k]).contains_points(centres).reshape(view.shape)
        drawn = view > view.max() / 2
        assert (truth != drawn).sum() / truth.sum() < 0.02  # only outline pixels may differ


def test_pliers_right_view_from_five_points_and_500_pairs_within_3x_the_quantisation_bound(pliers):
    scene, rendered = pliers
    run = run_edges(rendered.image, scene.config, CorrespondenceParams(selected_points=5, pairs=500),
                    RECIPES["pliers"])
    [m] = run.matches
    assert m.status == MATCHED and len(m.stage1.selected) == 5 and len(m.stage1.seeds) >= 1
    # Stage 2 leaves a point unmatched rather than guess it (a flat stretch, the aperture
    # problem), so a pair or two of the 500 may be missing with sensor noise.
    assert 495 <= len(m.pairs) <= 500
    # The detected right-view edge is the pliers' right view: its pixels lie on the projected outline.
    proj = project_pinhole(scene.config, scene.outlines_cam()[0])
    v, u = np.nonzero(m.stage1.mask)
    flat = lambda uv: np.column_stack([uv, np.zeros(len(uv))])  # noqa: E731  (pixels as z = 0 points)
    off, _ = outline_distance(flat(np.stack([u, v], 1) + 0.5), [flat(proj.uv[1])])
    assert np.percentile(off, 95) < 1.5
    err, _ = outline_distance(run.points_cam[0], scene.outlines_cam())
    bound = quantisation_bound(scene.config, run.points_cam[0])
    assert err.mean() < 3.0 * bound.mean()
    assert err.max() < 4e-3  # no stray pair (the bound is about 1.6 mm at this depth)


def test_pliers_semi_automatic_from_a_ground_truth_pixel(pliers):
    scene, rendered = pliers
    u, v = project_pinhole(scene.config, scene.outlines_cam()[0]).uv[0][3]
    run = run_edges(rendered.image, scene.config, CorrespondenceParams(pairs=50), RECIPES["pliers"],
                    selected_pixels=[(u, v)])
    [m] = run.matches
    assert m.status == MATCHED and len(m.pairs) == 50


def test_cluttered_scene_matches_separate_edges_and_reports_intersecting_views(cluttered):
    scene, rendered = cluttered
    run = run_edges(rendered.image, scene.config, CorrespondenceParams(pairs=500), RECIPES["cluttered"])
    names = [o.name for o in scene.objects]
    matched_objects = set()
    for m, P in zip(run.matches, run.points_cam):
        if m.status != MATCHED:
            assert len(P) == 0 and m.stage1.message
            continue
        err, which = outline_distance(P, scene.outlines_cam())
        assert len(set(which)) == 1  # one pair of edges, one object
        # Never a wrong pair: every point within 5 quantisation bounds (about 2 px of disparity;
        # a wrong edge or a wrong row would be tens of millimetres off).
        assert np.all(err < 5 * quantisation_bound(scene.config, P))
        matched_objects.add(names[which[0]])
    assert matched_objects == {"bar", "plate"}
    # The board is wider than the baseline: its two views overlap and their edges intersect.
    board = [m for m in run.matches if m.status == VIEWS_INTERSECT]
    assert len(board) == 1


def test_cluttered_segments_of_overlapping_views_are_matched_and_never_wrongly(cluttered):
    import dataclasses

    scene, rendered = cluttered
    prep = dataclasses.replace(RECIPES["cluttered"], segments=True)
    run = run_edges(rendered.image, scene.config, CorrespondenceParams(pairs=200, row_deviation_px=15), prep)
    names = [o.name for o in scene.objects]
    board_points = 0
    for m, P in zip(run.matches, run.points_cam):
        assert (m.status == MATCHED) == (len(P) > 0)
        if not len(P):
            continue
        err, which = outline_distance(P, scene.outlines_cam())
        assert len(set(which)) == 1 and np.all(err < 5 * quantisation_bound(scene.config, P)), (m.left, m.right)
        board_points += len(P) if names[which[0]] == "board" else 0
    # Segments of the board (whose two views overlap) between the crossings are matched.
    assert board_points >= 100


def test_pliers_with_three_times_the_sensor_noise_and_twice_the_blur_still_within_3x_the_bound():
    from psvs_sim.sensor.effects import SensorEffects

    scene = make_scene("pliers")
    noisy = render_scene(scene, SensorEffects(read_noise_dn=3.0, blur_sigma_px=1.0), seed=1)
    run = run_edges(noisy.image, scene.config, CorrespondenceParams(pairs=500), RECIPES["pliers"])
    [m] = run.matches
    assert m.status == MATCHED and len(m.pairs) >= 490
    err, _ = outline_distance(run.points_cam[0], scene.outlines_cam())
    assert err.mean() < 3.0 * quantisation_bound(scene.config, run.points_cam[0]).mean()
