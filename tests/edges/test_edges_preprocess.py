"""Pre-processing: Roberts cross orientation, thresholds, 4-connected edges."""

import cv2
import numpy as np
import pytest

from psvs_sim.experiments.edges.labels import label_edges
from psvs_sim.experiments.edges.preprocess import PreprocessParams, bridge_diagonals, preprocess, roberts
from psvs_sim.errors import InvalidInputError


def test_roberts_cross_is_the_hand_computed_corner_gradient():
    img = np.array([[0, 0, 9], [0, 4, 9], [0, 4, 9]], dtype=np.uint8)
    mag = roberts(img)
    # mag[v, u] = |I[v,u] - I[v+1,u+1]| + |I[v,u+1] - I[v+1,u]|
    # (0,0): |0-4| + |0-0| = 4; (0,1): |0-9| + |9-4| = 14; (1,0): |0-4| + |4-0| = 8; (1,1): |4-9| + |9-4| = 10
    assert mag[0, 0] == 4 and mag[0, 1] == 14 and mag[1, 0] == 8 and mag[1, 1] == 10
    assert np.all(mag[-1, :] == 0) and np.all(mag[:, -1] == 0)


def test_vertical_step_gives_a_one_pixel_edge_at_the_last_pixel_before_the_step():
    img = np.zeros((20, 30), np.uint8)
    img[:, 12:] = 200
    e = preprocess(img, PreprocessParams(filter="none"))
    cols = np.unique(np.nonzero(e.binary)[1])
    assert cols.tolist() == [11]  # the gradient between columns 11 and 12, at u = 11.5
    assert 0 <= e.threshold < 200  # Otsu: between the two levels (binary = gray > T)


def test_bridging_makes_8_connected_edges_4_connected_without_merging_edges():
    b = np.zeros((30, 30), bool)
    for i in range(20):
        b[5 + i, 3 + i] = True  # "\" diagonal
        b[25 - i, 8 + i] = True  # "/" diagonal
    b[0, 29] = True
    bb = bridge_diagonals(b)
    n8 = cv2.connectedComponents(b.astype(np.uint8), connectivity=8)[0]
    n4_before = cv2.connectedComponents(b.astype(np.uint8), connectivity=4)[0]
    n4 = cv2.connectedComponents(bb.astype(np.uint8), connectivity=4)[0]
    assert n4_before > n8 and n4 == n8 == cv2.connectedComponents(bb.astype(np.uint8), connectivity=8)[0]
    assert np.all(bb[b])


def test_edges_first_order_and_given_threshold():
    img = np.full((40, 40), 50, np.uint8)
    cv2.rectangle(img, (10, 10), (29, 29), 80, -1)  # contrast 30: after the 3x3 mean, Roberts |g1|+|g2| <= 40
    strong = preprocess(img, PreprocessParams(filter="mean", order="edges_first", threshold=8))
    weak = preprocess(img, PreprocessParams(filter="mean", order="edges_first", threshold=45))
    assert label_edges(strong.binary).n == 1 and not weak.binary.any()


@pytest.mark.parametrize(
    "kwargs, match",
    [({"filter": "gauss"}, "filter"), ({"ksize": 4}, "odd"), ({"order": "x"}, "order"), ({"threshold": -1}, "threshold")],
)
def test_bad_parameters_are_named(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        PreprocessParams(**kwargs)


def test_bad_images_are_refused():
    with pytest.raises(InvalidInputError, match="uint8"):
        preprocess(np.zeros((10, 10)))
    with pytest.raises(InvalidInputError, match="shape"):
        preprocess(np.zeros((10, 10, 4), np.uint8))
