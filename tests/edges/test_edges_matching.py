"""Both stages on synthetic complex images drawn from projected flat outlines (tests/edges/edge_synth.py)."""

import numpy as np
import pytest
from edge_synth import B_M, CENTRES, F_PX, complex_image, pliers_outline, project, reconstruct

from psvs_sim.experiments.edges.labels import label_edges
from psvs_sim.experiments.edges.matching import edge_at, match_automatic, match_selected
from psvs_sim.experiments.edges.params import CorrespondenceParams
from psvs_sim.experiments.edges.preprocess import ROBERTS_OFFSET_PX, PreprocessParams, preprocess
from psvs_sim.experiments.edges.stage1 import MATCHED, NO_CANDIDATE, VIEWS_INTERSECT
from psvs_sim.errors import InvalidInputError

Z = 0.55
ZP = Z - CENTRES["left"][2]
D_TRUE = F_PX * B_M / ZP  # 133.3 px for a flat object parallel to the image plane


def edges_of(outlines, params=PreprocessParams()):
    return label_edges(preprocess(complex_image(outlines), params).binary)


def test_pliers_right_view_found_from_five_points_with_the_true_disparity():
    edges = edges_of([pliers_outline(Z)])
    [m] = match_automatic(edges, CorrespondenceParams(selected_points=5, pairs=500), offset_px=ROBERTS_OFFSET_PX)
    assert m.status == MATCHED
    # The left view is the edge on the right (larger u), the match lies D_TRUE to its left.
    assert edges.u_mean[m.left] - edges.u_mean[m.right] == pytest.approx(D_TRUE, abs=1.0)
    assert abs(m.stage1.distance_px - D_TRUE) <= 1.0
    # Parallel to the image plane: (nearly) every selected pixel hits at the same distance.
    assert m.stage1.population.max() >= 4
    assert len(m.pairs) == 500 and m.unmatched_points == 0
    assert np.all(np.abs(m.pairs[:, 4] - D_TRUE) <= 1.0)
    # Right-view edge = the whole component of the right view.
    assert m.stage1.mask.sum() == edges.count[m.right]


def test_pliers_points_lie_on_the_outline_within_the_quantisation_bound():
    outline = pliers_outline(Z)
    edges = edges_of([outline])
    [m] = match_automatic(edges, CorrespondenceParams(pairs=500), offset_px=ROBERTS_OFFSET_PX)
    P = reconstruct(m.pairs[:, :2], m.pairs[:, 2:4])
    sigma_d = np.sqrt(2 / 12)  # two independent uniform pixel quantisations
    dz = ZP**2 / (F_PX * B_M) * sigma_d
    assert abs(P[:, 2].mean() - Z) < dz  # unbiased depth
    assert P[:, 2].std() < 1.5 * dz
    # Lateral: within a pixel footprint of the outline polygon (its edges, sampled densely).
    seg = np.concatenate([np.linspace(a, b, 200) for a, b in zip(outline, np.roll(outline, -1, axis=0))])
    dist = np.min(np.linalg.norm(P[:, None, :2] - seg[None, :, :2], axis=2), axis=1)
    assert np.mean(dist) < ZP / F_PX  # mean lateral distance below one pixel at that depth


def test_semi_automatic_selection_propagates_a_pixel_to_its_edge():
    outline = pliers_outline(Z)
    edges = edges_of([outline])
    u, v = project(outline, "left")[5]  # a vertex of the left view's outline
    label = edge_at(edges, u, v, radius_px=2)
    assert edges.u_mean[label] > edges.u_mean.max() - 1  # the right-most edge: the left view
    [m] = match_selected(edges, [(u, v)], CorrespondenceParams())
    assert m.status == MATCHED and m.left == label
    with pytest.raises(InvalidInputError, match="no edge pixel within 5 px"):
        edge_at(edges, 5, 5)
    with pytest.raises(InvalidInputError, match="outside"):
        edge_at(edges, 900, 5)


def test_an_edge_of_one_view_alone_has_no_candidate():
    img = complex_image([pliers_outline(Z)])
    from edge_synth import W

    img[:, : W // 2] = 200  # erase the right view (it lies at smaller u)
    edges = label_edges(preprocess(img).binary)
    [m] = match_automatic(edges, CorrespondenceParams())
    assert m.status == NO_CANDIDATE and len(m.pairs) == 0


def test_overlapping_views_intersect_and_are_reported_not_paired():
    wide = np.array([[-0.09, -0.04, Z], [0.08, -0.05, Z], [0.10, 0.04, Z], [-0.07, 0.05, Z]])  # wider than b
    narrow = pliers_outline(Z, x0=0.0, y0=0.0, scale=0.3) + [0.0, 0.12, 0.0]
    # The paper's recipe for overlapping views (Fig. 10): mean filter, Roberts, T = 8, so
    # that the boundaries inside the overlap (one view over the other) are edges too.
    edges = edges_of([wide, narrow], PreprocessParams(filter="mean", order="edges_first", threshold=8))
    res = match_automatic(edges, CorrespondenceParams(), offset_px=ROBERTS_OFFSET_PX)
    statuses = sorted(m.status for m in res)
    assert statuses == [MATCHED, VIEWS_INTERSECT]
    [ok] = [m for m in res if m.status == MATCHED]
    assert np.all(np.abs(ok.pairs[:, 4] - D_TRUE) <= 1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"selected_points": 1}, "selected_points must lie in \\[2, 100\\]"),
        ({"selected_points": 101}, "selected_points"),
        ({"pairs": 2}, "pairs must lie in \\[3, 1000\\]"),
        ({"pairs": 1001}, "pairs"),
        ({"row_deviation_px": -1}, "row_deviation_px must be an integer >= 0"),
        ({"pixel_excess_pct": -5}, "pixel_excess_pct"),
        ({"selected_points": 2.5}, "integer"),
    ],
)
def test_parameters_outside_the_papers_ranges_are_refused(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        CorrespondenceParams(**kwargs)


def test_correspondence_image_colours_both_edges_alike_and_draws_the_pair_lines():
    from psvs_sim.experiments.edges.figures import correspondence_image, selection_image
    from psvs_sim.experiments.edges.pipeline import EdgeRun

    edge_image = preprocess(complex_image([pliers_outline(Z)]))
    edges = label_edges(edge_image.binary)
    params = CorrespondenceParams(pairs=20)
    matches = match_automatic(edges, params, offset_px=ROBERTS_OFFSET_PX)
    run = EdgeRun(edge_image, params, edges, matches, [np.zeros((len(m.pairs), 3)) for m in matches])
    [m] = matches
    sel = selection_image(run)
    img = correspondence_image(run, max_lines=10)
    left_colour = sel[edges.labels == m.left][0]
    assert np.all(sel[edges.labels == m.left] == left_colour)
    assert not np.any(np.all(sel[edges.labels == m.right] == left_colour, axis=1))  # not yet detected
    assert np.all(img[edges.labels == m.right] == left_colour)  # detected: the initial edge's colour
    # Lines: on the row of a drawn pair, pixels between the two edges are painted.
    ul, vl, ur, _ = m.pairs[0, :4]
    row = img[int(round(vl)), int(round(ur)) + 3 : int(round(ul)) - 3]
    assert np.count_nonzero(row.any(axis=1)) > 0.9 * len(row)


def test_a_long_horizontal_edge_of_one_view_is_not_taken_for_intersecting_views():
    from edge_synth import W

    strip = np.array([[-0.02, 0.0, Z], [0.25, 0.0, Z], [0.25, 0.004, Z], [-0.02, 0.004, Z]])  # 365 px long
    img = complex_image([strip])
    img[:, : W // 2 + 10] = 200  # keep the left view only
    edges = label_edges(preprocess(img).binary)
    # Its own rows hold the edge over hundreds of pixels, all inside the disparity interval.
    [m] = match_automatic(edges, CorrespondenceParams(min_disparity_px=50, max_disparity_px=300))
    assert m.status == NO_CANDIDATE


def test_a_tilted_object_is_found_from_few_seeds_as_in_fig_6():
    from psvs_sim.experiments.edges.accuracy import outline_distance
    from psvs_sim.geometry import rot_y, rot_z

    R = rot_y(np.radians(55.0)) @ rot_z(np.radians(10.0))  # depth varies by 80 mm across the plate
    quad = np.array([[-0.05, -0.04, 0.0], [0.05, -0.04, 0.0], [0.05, 0.04, 0.0], [-0.05, 0.04, 0.0]]) @ R.T + [0, 0, 0.6]
    edges = edges_of([quad])
    [m] = match_automatic(edges, CorrespondenceParams(selected_points=7, pairs=100), offset_px=ROBERTS_OFFSET_PX)
    # Not parallel to the image plane: fewer than the 7 selected pixels meet the right view at
    # one distance, yet the seeds found there propagate to the whole right view.
    assert m.status == MATCHED and m.stage1.population.max() < 7
    assert m.stage1.mask.sum() == edges.count[m.right]
    d = m.pairs[:, 4]
    assert d.max() - d.min() > 10  # the disparity varies along the edge
    err, _ = outline_distance(reconstruct(m.pairs[:, :2], m.pairs[:, 2:4]), [quad])
    zp = 0.6 + B_M / 2
    sigma_z = zp**2 / (F_PX * B_M) * np.sqrt(2 / 12)
    assert err.mean() < 1.5 * sigma_z and err.max() < 5 * sigma_z
