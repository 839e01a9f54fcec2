"""Circle-grid detection and indexing (Algorithm 2) on drawn images with known centres: a
distorted grid per half, a dark apex band, board edges, the reference mark; and the errors
for a band without circles, a missing reference and a grid that cannot be indexed."""

import cv2
import numpy as np
import pytest

from psvs_sim.experiments.lut.circle_grid import detect_circles, find_split, grids_from_image, index_grid, select_band
from psvs_sim.errors import InvalidInputError

W, H = 420, 300


def centre_of(i, j, half):
    # smoothly distorted grids: the spacing grows across each half (as behind the prism)
    u0 = 95.0 if half == "left" else 320.0
    u = u0 + 15.0 * i + 0.25 * i * i + 0.3 * j
    v = 150.0 + 14.0 * j + 0.2 * i * j
    return u, v


def draw(ref=True, circles=True, jitter=None):
    img = np.full((H, W), 220, np.float32)
    img[:, 195:225] = 0  # the band lost to total internal reflection
    img[:, :8] = 0  # outside the board
    truth = {"left": {}, "right": {}}
    if circles:
        hi = np.zeros((H * 8, W * 8), np.uint8)
        for half in ("left", "right"):
            for i in range(-5, 6):
                for j in range(-9, 10):
                    u, v = centre_of(i, j, half)
                    if jitter is not None:
                        u, v = u + jitter[0](i, j), v + jitter[1](i, j)
                    if not (14 < u < 188 or 232 < u < W - 8) or not 8 < v < H - 8:
                        continue
                    truth[half][(i, j)] = (u, v)
                    c = (int(round((u + 0.5) * 8 - 0.5)), int(round((v + 0.5) * 8 - 0.5)))
                    cv2.circle(hi, c, 36, 255, -1)
                    if ref and (i, j) == (0, 0):
                        cv2.circle(hi, c, 14, 0, -1)
        cover = cv2.resize(hi.astype(np.float32) / 255.0, (W, H), interpolation=cv2.INTER_AREA)
        img = img * (1 - cover) + 10.0 * cover
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[:, :, 0] = np.clip(img, 0, 255).astype(np.uint8)
    rgb[:, :, 1] = (0.1 * img).astype(np.uint8)
    return rgb, truth


def test_detects_indexes_and_matches_both_halves():
    rgb, truth = draw()
    g = grids_from_image(rgb, "red")
    assert 195 <= g.split_u <= 225
    for half, grid in (("left", g.left), ("right", g.right)):
        assert set(grid) == set(truth[half])
        err = np.array([np.subtract(grid[k], truth[half][k]) for k in grid])
        assert np.abs(err).max() < 0.1, half
    # the same index is the same target circle in both halves
    assert set(g.left) & set(g.right) == set(truth["left"]) & set(truth["right"])


def test_reference_mark_is_found_and_never_a_circle():
    rgb, truth = draw()
    b = select_band(rgb, "red")
    det = detect_circles(b, np.broadcast_to(np.arange(W)[None, :] < 200, (H, W)))
    assert len(det.centres) == len(truth["left"])  # no mark, no board edge, no band among the circles
    assert np.hypot(*(det.centres[det.reference] - centre_of(0, 0, "left"))) < 0.1


def test_band_without_circles_is_a_clear_error():
    rgb, _ = draw(circles=False)
    with pytest.raises(InvalidInputError, match="no circles detected in the left half of the red band"):
        grids_from_image(rgb, "red")
    with pytest.raises(InvalidInputError, match="black"):
        grids_from_image(rgb, "blue")  # nothing at all in the blue channel


def test_missing_reference_is_a_clear_error():
    rgb, _ = draw(ref=False)
    with pytest.raises(InvalidInputError, match="no reference circle"):
        grids_from_image(rgb, "red")


def test_hexagonal_grid_cannot_be_indexed():
    # a hexagonal lattice has no vertical neighbours: it is not the thesis' rectangular grid
    pts = np.array([[100.0 + 15 * i + 7.5 * (j % 2), 100.0 + 13 * j] for j in range(-3, 4) for i in range(-3, 4)])
    ref = int(np.argmin(np.hypot(pts[:, 0] - 100, pts[:, 1] - 100)))
    with pytest.raises(InvalidInputError, match="grid cannot be indexed"):
        index_grid(pts, ref)
    with pytest.raises(InvalidInputError, match="no reference"):
        index_grid(pts, None)


def test_bad_images():
    with pytest.raises(InvalidInputError, match=r"\(H, W, 3\)"):
        select_band(np.zeros((10, 10)), "red")
    with pytest.raises(InvalidInputError, match="band must be one of"):
        select_band(np.zeros((10, 10, 3)), "infrared")
    with pytest.raises(InvalidInputError, match="dark band"):
        find_split(np.full((50, 60), 200.0))
