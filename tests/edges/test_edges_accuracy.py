"""The first-order quantisation bound against a Monte Carlo of uniform pixel errors, and the
outline distance against hand-computed values."""

import numpy as np
import pytest

from psvs_sim.experiments.edges.accuracy import outline_distance, quantisation_sigma
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.projection import project_pinhole
from psvs_sim.optics.reconstruction import reconstruct


@pytest.mark.parametrize("point", [(0.0, 0.0, 0.75), (0.06, -0.05, 0.6), (-0.04, 0.08, 1.2)])
def test_bound_matches_monte_carlo_of_uniform_pixel_quantisation(point):
    cfg = PSVSConfig()
    rng = np.random.default_rng(3)
    uv = project_pinhole(cfg, np.array([point])).uv[:, 0, :]  # (2 views, 2)
    n = 40000
    noise = rng.uniform(-0.5, 0.5, (n, 3))  # u_left, u_right, shared v (same row in case 2)
    left = np.column_stack([uv[0, 0] + noise[:, 0], uv[0, 1] + noise[:, 2]])
    right = np.column_stack([uv[1, 0] + noise[:, 1], uv[1, 1] + noise[:, 2]])
    P = reconstruct(cfg, left, right)
    rms = np.sqrt(np.mean((P - np.array(point)) ** 2, axis=0))
    sigma = quantisation_sigma(cfg, np.array([point]))[0]
    # Depth exactly to first order; lateral terms bound the Monte Carlo (they add the pixel
    # and depth terms as if independent, while u_left enters both).
    assert rms[2] == pytest.approx(sigma[2], rel=0.05)
    assert np.all(rms[:2] <= sigma[:2] * 1.05) and np.all(rms[:2] >= 0.5 * sigma[:2])


def test_outline_distance_by_hand():
    square = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]])
    tri = np.array([[5.0, 5.0, 5.0], [6.0, 5.0, 5.0], [5.0, 6.0, 5.0]])
    pts = np.array([[0.5, -0.2, 1.0], [0.5, 0.5, 1.0], [2.0, 2.0, 1.0], [0.5, 0.0, 1.3], [5.2, 5.2, 5.0]])
    d, which = outline_distance(pts, [square, tri])
    assert d == pytest.approx([0.2, 0.5, np.sqrt(2.0), 0.3, 0.2])
    assert which.tolist() == [0, 0, 0, 0, 1]
