"""LED blob detection: sub-pixel centroids, their noise estimate, rejection of non-LEDs,
ambient light, ROI, and bad input."""

import cv2
import numpy as np
import pytest
from led_synth import spot_image

from psvs_sim.errors import InvalidInputError
from psvs_sim.perception.detection import DetectorSettings, detect_blobs

PTS = np.array([[100.3, 80.7], [250.55, 81.1], [400.9, 300.25], [520.0, 420.5], [33.45, 440.8], [600.2, 30.6]])


def _match(blobs, pts):
    got = np.array([b.centroid for b in blobs])
    d = np.linalg.norm(got[:, None] - pts[None], axis=2)
    return d.min(axis=0)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
def test_noise_free_centroids_are_sub_pixel(dtype):
    det = detect_blobs(spot_image(PTS, dtype=dtype))
    assert len(det.blobs) == 6
    assert _match(det.blobs, PTS).max() < 0.03  # 8-bit quantisation and window truncation only


def test_centroid_noise_estimate_matches_monte_carlo():
    rng = np.random.default_rng(0)
    errs, sig = [], []
    for _ in range(60):
        det = detect_blobs(spot_image(PTS, noise=0.01, rng=rng))
        assert len(det.blobs) == 6
        got = np.array([b.centroid for b in det.blobs])
        idx = np.linalg.norm(got[:, None] - PTS[None], axis=2).argmin(axis=1)
        errs.append(got - PTS[idx])
        sig += [b.sigma_px for b in det.blobs]
    measured = np.std(np.concatenate(errs))
    assert 0.7 < measured / np.median(sig) < 1.4, (measured, np.median(sig))


def test_ambient_light_gradient_and_noise():
    img = spot_image(PTS, noise=0.01, rng=np.random.default_rng(1)).astype(float)
    img += np.linspace(0, 40, img.shape[1])[None, :]  # stray light growing across the image
    det = detect_blobs(np.clip(img, 0, 255).astype(np.uint8))
    assert len(det.blobs) == 6 and _match(det.blobs, PTS).max() < 0.1


def test_non_led_blobs_are_rejected():
    img = spot_image(PTS[:2])
    cv2.circle(img, (300, 240), 12, 200, 2)  # a ring (reflection of a round rim)
    cv2.line(img, (420, 100), (500, 110), 220, 2)  # a streak
    cv2.rectangle(img, (50, 300), (130, 400), 250, -1)  # a lit window: too large
    det = detect_blobs(img)
    assert len(det.blobs) == 2
    assert det.n_rejected == 3
    assert _match(det.blobs, PTS[:2]).max() < 0.03


def test_saturated_core_is_accepted_off_centre_glint_rejected():
    img = spot_image(PTS[:1], amplitude=3.0, sigma_px=2.0)  # clipped core, still an LED
    det = detect_blobs(img)
    assert len(det.blobs) == 1 and det.blobs[0].saturated_fraction > 0.2
    assert _match(det.blobs, PTS[:1]).max() < 0.05
    glint = spot_image(np.array([[300.0, 200.0]]), amplitude=0.3, sigma_px=3.0)
    glint[197:199, 302:304] = 255  # a saturated speck at the rim of a dim blob
    assert len(detect_blobs(glint).blobs) == 0


def test_saturated_and_blank_images():
    det = detect_blobs(np.full((480, 640), 255, np.uint8))
    assert det.saturated_image and det.blobs == []
    assert detect_blobs(np.zeros((480, 640), np.uint8)).blobs == []


def test_roi_gives_full_image_coordinates():
    img = spot_image(PTS)
    det = detect_blobs(img, roi=(200, 40, 460, 340))
    got = np.array([b.centroid for b in det.blobs])
    assert len(got) == 2
    assert np.allclose(np.sort(got[:, 0]), [250.55, 400.9], atol=0.03)


def test_colour_image_uses_the_red_channel():
    gray = spot_image(PTS)
    rgb = np.zeros(gray.shape + (3,), np.uint8)
    rgb[..., 0] = gray
    rgb[50:60, 50:60, 2] = 255  # a blue light: not an LED of the TOB
    assert len(detect_blobs(rgb).blobs) == 6
    assert len(detect_blobs(rgb, DetectorSettings(channel="max")).blobs) == 7


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((480, 640), np.int32),
        np.zeros((480, 640), bool),
        np.zeros((480, 640, 2), np.uint8),
        np.zeros((0, 0), np.uint8),
        np.zeros((4, 4), np.uint8),
        np.full((480, 640), np.nan, np.float32),
        [[0, 1], [2, 3]],
    ],
)
def test_bad_images_raise_a_clear_error(image):
    with pytest.raises(InvalidInputError):
        detect_blobs(image)


def test_bad_settings_raise():
    with pytest.raises(InvalidInputError):
        DetectorSettings(channel="infrared")
    with pytest.raises(InvalidInputError):
        DetectorSettings(min_area_px=10, max_area_px=5)
    with pytest.raises(InvalidInputError):
        detect_blobs(spot_image(PTS), roi=(700, 500, 800, 600))


def _same_blob(a, b):
    return (np.array_equal(a.centroid, b.centroid) and a.area_px == b.area_px and a.bbox == b.bbox
            and (a.flux, a.peak, a.saturated_fraction, a.background, a.elongation)
            == (b.flux, b.peak, b.saturated_fraction, b.background, b.elongation))


def test_a_blob_is_measured_the_same_whatever_else_is_in_the_frame():
    """Blobs are measured together (one padded stack per patch size): a blob's numbers must
    depend on its own neighbourhood only, not on the other blobs of the frame."""
    rng = np.random.default_rng(5)
    base = spot_image(PTS[:1], noise=0.008, rng=rng).astype(float)
    alone = detect_blobs(base.astype(np.uint8))
    assert len(alone.blobs) == 1
    busy = base.copy()
    cv2.circle(busy, (450, 300), 20, 180, -1)  # a lamp: a patch of another size
    busy += spot_image(PTS[2:], amplitude=0.6, sigma_px=2.5, background=0.0).astype(float)
    busy[0:3, 637:640] = 200  # a spot clipped by the image corner
    det = detect_blobs(np.clip(busy, 0, 255).astype(np.uint8))
    # the same threshold (the contrast floor) ...
    assert det.threshold == alone.threshold
    # ... and the LED alone or among the others: identical blob (its centroid noise scales
    # with the frame's noise estimate, which the extra spots move a little)
    match = [b for b in det.blobs if np.linalg.norm(b.centroid - PTS[0]) < 1]
    assert len(match) == 1 and _same_blob(match[0], alone.blobs[0])
    assert match[0].sigma_px / det.noise_sigma == pytest.approx(alone.blobs[0].sigma_px / alone.noise_sigma, rel=1e-12)
    assert det.n_components >= 6


def test_roi_search_equals_search_of_the_cropped_image():
    img = spot_image(PTS, noise=0.01, rng=np.random.default_rng(6))
    x0, y0, x1, y1 = 93, 75, 411, 309  # sizes that are not whole 8-pixel cells
    det = detect_blobs(img, roi=(x0, y0, x1, y1))
    crop = detect_blobs(img[y0:y1, x0:x1].copy())
    assert len(det.blobs) == len(crop.blobs) == 3
    assert (det.background, det.noise_sigma, det.threshold) == (crop.background, crop.noise_sigma, crop.threshold)
    for a, b in zip(det.blobs, crop.blobs):
        assert np.allclose(a.centroid, b.centroid + [x0, y0], rtol=0, atol=1e-9)
        assert a.bbox == (b.bbox[0] + x0, b.bbox[1] + y0, *b.bbox[2:]) and a.flux == b.flux and a.sigma_px == b.sigma_px


def test_tiny_blobs_without_wings():
    """wing_px=0: a blob's support is its own pixels; a single pixel, a pair and a 2x2 square
    have their centroids where the pixel weights put them."""
    img = np.full((120, 160), 10, np.uint8)
    img[20, 30] = 200
    img[60, 80:82] = (150, 250)
    img[90:92, 120:122] = 220
    det = detect_blobs(img, DetectorSettings(wing_px=0, min_area_px=1))
    got = sorted((b.area_px, *b.centroid, b.flux) for b in det.blobs)
    want = [(1, 30.0, 20.0, 190 / 255), (2, 80 + 240 / (140 + 240), 60.0, 380 / 255), (4, 120.5, 90.5, 4 * 210 / 255)]
    assert np.allclose(got, want, rtol=0, atol=1e-12), got
