"""LED detection against truths computed here by hand: the frame statistics from the
documented sample, every field of a blob drawn in NumPy (area counted, centroid and second
moments by the plain formulas, flux and centroid noise summed pixel by pixel), the shape
limits at their boundaries, connected components against SciPy's labelling, and the
fields of every early return."""

import math

import numpy as np
import pytest
from scipy import ndimage

from psvs_sim.errors import InvalidInputError
from psvs_sim.perception.detection import Detection, DetectorSettings, _monomials, brightness, detect_blobs

BG, LEVEL = 40, 200  # uint8 counts of the plate and of a flat (hard-edged) LED
THR8 = BG + 0.12 * 255  # the contrast floor: 6 x the half-count noise floor (3 counts) is less


def _frame(h=120, w=160, value=BG, dtype=np.uint8):
    return np.full((h, w), value, dtype)


def _ellipse(shape, u, v, a, b, angle=0.0):
    """Mask of the pixel centres inside the ellipse of semi-axes a (along ``angle``) and b."""
    y, x = np.mgrid[: shape[0], : shape[1]].astype(float)
    c, s = math.cos(angle), math.sin(angle)
    du, dv = x - u, y - v
    return ((c * du + s * dv) / a) ** 2 + ((-s * du + c * dv) / b) ** 2 <= 1.0


def _moments_by_hand(mask):
    """Centroid and the principal variances of a pixel set (plain formulas, no OpenCV)."""
    y, x = np.nonzero(mask)
    cov = np.cov(np.stack([x, y]).astype(float), bias=True)
    lmin, lmax = np.linalg.eigvalsh(cov)
    return (x.mean(), y.mean()), lmin, lmax


def _one(det):
    assert len(det.blobs) == 1, det
    return det.blobs[0]


# -- frame statistics ---------------------------------------------------------------------


def _documented_statistics(img):
    """Background: the lower median of the pixels at (4 + 9 i, 4 + 9 j) (the last column
    left out, it has no right neighbour); noise: the rms of those pixels' differences with
    their right neighbours, within 5 MAD of the differences (lower medians), over sqrt(2)."""
    sample = img[4::9, 4:-1:9].astype(float)
    right = img[4::9, 5::9].astype(float)[:, : sample.shape[1]]
    flat = np.sort(sample.ravel())
    diff = sample - right
    mad = np.sort(np.abs(diff).ravel())[(diff.size - 1) // 2]
    inl = diff[np.abs(diff) <= 5 * mad]
    assert inl.size < diff.size  # the specks were left out ...
    assert np.sqrt(np.mean(diff**2)) > 1.5 * np.sqrt(np.mean(inl**2))  # ... and would have counted
    return flat[(flat.size - 1) // 2], math.sqrt(np.mean(inl**2) / 2), flat.size


def test_background_and_noise_are_the_documented_statistics_of_every_ninth_pixel():
    """uint8 pixels with bright specks, 303 columns: the last sampled column is 301, the
    last but one of the image."""
    rng = np.random.default_rng(11)
    img = rng.integers(30, 60, (200, 303)).astype(np.uint8)
    img[::7, ::5] = 250  # bright specks: outliers of the differences
    background, noise, _ = _documented_statistics(img)
    det = detect_blobs(img)  # the specks are single pixels, not measured
    assert det.background == background / 255
    assert det.noise_sigma == pytest.approx(noise / 255, rel=1e-12)
    assert det.threshold == pytest.approx((background + max(6 * noise, 0.12 * 255)) / 255, rel=1e-12)


def test_the_background_of_an_even_sample_is_its_lower_middle_value():
    """Float pixels on a grid of 2^-16 (exact in float32: the sample's values as they are),
    16384 levels, so the two middle values of the even sample (22 x 34) differ."""
    rng = np.random.default_rng(12)
    img = rng.integers(6554, 6554 + 2**14, (200, 303)) / 2**16  # 0.1 to 0.35
    img[::7, ::5] = 0.95
    background, noise, n = _documented_statistics(img)
    assert n % 2 == 0
    flat = np.sort(img[4::9, 4:-1:9].ravel())
    assert flat[n // 2 - 1] < flat[n // 2]
    det = detect_blobs(img)  # the specks are single pixels, not measured
    assert det.background == background
    assert det.noise_sigma == pytest.approx(noise, rel=1e-12)


def test_an_integer_image_with_a_zero_mad_counts_differences_up_to_5_counts():
    """Sampled pixels' right neighbours equal (6 sampled rows in 10), 3 counts up (2.5 in
    10) or 7 counts up (1.5 in 10): the MAD is 0, the 1-count floor of integer images
    makes 5 counts the limit, so the 3s are noise and the 7s outliers."""
    img = np.full((180, 91), 100, np.uint8)  # 20 sampled rows of 10 pixels
    img[4 + 9 * 12 :: 9, 5::9] = 103  # rows 12-16 of the sample
    img[4 + 9 * 17 :: 9, 5::9] = 107  # rows 17-19
    det = detect_blobs(img)
    assert det.noise_sigma == pytest.approx(math.sqrt(5 * 9 / 17 / 2) / 255, rel=1e-12)


def test_noise_estimate_of_gaussian_noise_with_bright_spots_in_the_sample():
    """White noise of sigma 0.01 plus bright pixels on a fifth of the sampled rows: the
    estimate is sigma. Over seeds 0-19 (about 3000 inlier differences) its error is
    +0.4 % +- 1.2 % (worst 2.6 %): 3.5 %, 3x the spread, allowed; the specks would make it
    26 times larger (0.26)."""
    rng = np.random.default_rng(3)
    img = 0.1 + rng.normal(0.0, 0.01, (480, 640))
    img[4::45, 4::9] = 0.9  # every fifth sampled row
    det = detect_blobs(img)
    assert det.noise_sigma == pytest.approx(0.01, rel=0.035)


def test_a_ramp_of_one_thousandth_a_pixel_has_a_noise_of_its_slope_over_root_two():
    """Each horizontal neighbour difference of the ramp is -1e-3: rms 1e-3, noise 1e-3/sqrt(2)
    (above the 1e-4 floor of float images). The background is the ramp at the middle one of
    the 71 sampled columns (4, 13, ..., 634): x = 4 + 9 * 35 = 319."""
    x = np.arange(640, dtype=float)
    img = np.repeat((0.1 + 1e-3 * x)[None, :], 480, axis=0)
    det = detect_blobs(img)
    # float32 samples (each difference off by up to 6e-8, two roundings near 0.7): measured
    # 1.2e-6 relative for the noise, 5.7e-10 for the background; 3x allowed
    assert det.noise_sigma == pytest.approx(1e-3 / math.sqrt(2), rel=3.7e-6)
    assert det.background == pytest.approx(0.1 + 1e-3 * 319, rel=1.7e-9)
    # x > 439 is above the threshold: one component, too large
    assert det.blobs == [] and det.n_components == 1 and det.n_rejected == 1


@pytest.mark.parametrize("dtype, full, floor", [(np.uint8, 255, 0.5), (np.uint16, 65535, 0.5),
                                                (np.float32, 1.0, 1e-4), (np.float64, 1.0, 1e-4)])
def test_a_noise_free_frame_gets_the_noise_floor_and_the_contrast_floor(dtype, full, floor):
    """A flat plate and one square LED: the noise is the floor (half a count for integers,
    1e-4 of full scale for floats), the threshold the 12 % contrast floor above the plate."""
    bg = 0.2  # 51 of 255, 13107 of 65535: whole counts
    img = np.full((64, 96), bg * full, np.float64)
    img[20:25, 30:35] = 0.8 * full
    det = detect_blobs(img.astype(dtype))
    # float32 rounding of the floats' pixels: 1.5e-8 (background), 4e-8 (flux) measured, 3x allowed
    assert det.background == pytest.approx(bg, rel=4.5e-8)
    assert det.noise_sigma == pytest.approx(floor / full, rel=1e-12)
    assert det.threshold == pytest.approx(det.background + 0.12, rel=1e-12)
    assert (det.n_components, det.n_rejected, det.saturated_image, det.roi, det.notes) == (1, 0, False, None, [])
    b = _one(det)
    assert b.area_px == 25 and np.allclose(b.centroid, [32, 22], rtol=0, atol=1e-12)
    assert b.flux == pytest.approx(25 * (0.8 - bg), rel=1.2e-7)


def test_a_float_frame_with_exact_differences_keeps_the_floor():
    """Noise-free floats with bright pixels on a third of the sampled places: the MAD of the
    differences is 0, so only exact zeros are inliers (a floor of 1e-6 of full scale):
    the noise is the 1e-4 floor, not the specks' differences."""
    img = np.full((90, 90), 0.2)
    img[4::27, 4::9] = 0.95
    det = detect_blobs(img)  # the specks are single pixels, not measured
    assert det.noise_sigma == 1e-4


def test_differences_of_exactly_5_mad_are_inliers():
    """A plate whose sampled pixels' right neighbours are 1 count up (7 rows of the sample
    in 10) or 5 counts up (3 in 10): the MAD is 1 count, the differences of 5 are at 5 MAD,
    in: rms sqrt(0.7 + 0.3 * 25) counts."""
    img = np.full((90, 91), 100, np.uint8)  # 10 sampled rows of 10 pixels
    img[4::9, 5::9] = 101
    img[4 + 9 * 7 :: 9, 5::9] = 105
    det = detect_blobs(img)
    assert det.noise_sigma == pytest.approx(math.sqrt((0.7 + 0.3 * 25) / 2) / 255, rel=1e-12)


def test_a_saturated_frame_returns_its_statistics_and_nothing_else():
    img = np.full((64, 64), 252, np.uint8)  # above 98 % of 255 = 249.9
    det = detect_blobs(img, roi=(-4, 10, 40, 100))
    assert det.blobs == [] and det.saturated_image
    assert det.background == 252 / 255 and det.noise_sigma == 0.5 / 255 and det.threshold == 1.0
    assert (det.n_components, det.n_rejected, det.roi, det.notes) == (0, 0, (0, 10, 40, 64), ["image saturated"])


def test_a_background_too_bright_for_the_contrast_floor():
    img = np.full((64, 64), 240, np.uint8)  # 240 + 30.6 is beyond full scale
    img[10:14, 10:14] = 255
    det = detect_blobs(img)
    assert det.blobs == [] and not det.saturated_image
    assert det.background == 240 / 255 and det.noise_sigma == 0.5 / 255
    assert det.threshold == pytest.approx((240 + 0.12 * 255) / 255, rel=1e-12)
    assert (det.n_components, det.n_rejected, det.roi, det.notes) == (0, 0, None, ["background too bright"])


def test_a_detection_made_without_the_flag_is_not_of_a_saturated_image():
    det = Detection([], 0.1, 0.01, 0.2, 0, 0)
    assert det.saturated_image is False and det.roi is None and det.notes == []


# -- one blob, every field ----------------------------------------------------------------


def test_flat_disc_every_field_against_the_pixels():
    """A hard-edged disc of radius 4.3 at (70.3, 50.6) on a flat plate: area, centroid,
    flux, peak, background, elongation, bbox from its pixels; a flat top (plateau 1), so its
    centroid noise adds the edge jitter 1/12 / (pi r_eq) to the noise term, which with
    wing_px=0 sums over its own pixels."""
    img = _frame()
    mask = _ellipse(img.shape, 70.3, 50.6, 4.3, 4.3)
    img[mask] = LEVEL
    (uc, vc), lmin, lmax = _moments_by_hand(mask)
    area = int(mask.sum())
    for wing in (0, 2):
        det = detect_blobs(img, DetectorSettings(wing_px=wing))
        b = _one(det)
        assert b.area_px == area
        np.testing.assert_allclose(b.centroid, [uc, vc], rtol=0, atol=1e-9)
        assert b.flux == pytest.approx(area * (LEVEL - BG) / 255, rel=1e-12)
        assert b.peak == LEVEL / 255 and b.background == BG / 255 and b.saturated_fraction == 0.0
        assert b.elongation == pytest.approx(math.sqrt(lmax / lmin), rel=1e-9)
        ys, xs = np.nonzero(mask)
        assert b.bbox == (xs.min() - wing, ys.min() - wing, np.ptp(xs) + 1 + 2 * wing, np.ptp(ys) + 1 + 2 * wing)
    det = detect_blobs(img, DetectorSettings(wing_px=0))
    ys, xs = np.nonzero(mask)
    spread = ((xs - uc) ** 2 + (ys - vc) ** 2).sum()
    flux = area * (LEVEL - BG) / 255
    want = math.sqrt(det.noise_sigma**2 * spread / 2 / flux**2 + 1 / 12 / (math.pi * math.sqrt(area / math.pi)))
    assert det.noise_sigma == 0.5 / 255
    assert _one(det).sigma_px == pytest.approx(want, rel=1e-9)


def test_the_wings_of_a_flat_disc_weigh_nothing_but_count_in_the_noise():
    """Default wings (2 px, OpenCV's 5x5 ellipse): the flux and centroid are the disc's own
    (its wings are the plate, weight 0), the noise term sums over the dilated support."""
    img = _frame()
    mask = _ellipse(img.shape, 80.55, 60.2, 3.6, 3.6)
    img[mask] = LEVEL
    support = ndimage.binary_dilation(mask, structure=np.array([[0, 0, 1, 0, 0], [1] * 5, [1] * 5, [1] * 5, [0, 0, 1, 0, 0]], bool))
    (uc, vc), _, _ = _moments_by_hand(mask)
    ys, xs = np.nonzero(support)
    spread = ((xs - uc) ** 2 + (ys - vc) ** 2).sum()
    area = int(mask.sum())
    flux = area * (LEVEL - BG) / 255
    det = detect_blobs(img)
    want = math.sqrt(det.noise_sigma**2 * spread / 2 / flux**2 + 1 / 12 / (math.pi * math.sqrt(area / math.pi)))
    assert _one(det).sigma_px == pytest.approx(want, rel=1e-9)


def test_gaussian_spot_centroid_flux_and_noise_without_edge_jitter():
    """A smooth spot (no plateau: no edge term) on a flat float plate, wing_px=0: the
    centroid is the weighted mean of the pixels above threshold, the flux their sum above
    the plate, sigma_px = noise sqrt(sum r^2 / 2) / flux over those pixels."""
    h, w = 64, 80
    y, x = np.mgrid[:h, :w].astype(float)
    u0, v0, s = 40.3, 30.7, 1.8
    spot = 0.6 * np.exp(-((x - u0) ** 2 + (y - v0) ** 2) / (2 * s * s))
    img = 0.05 + np.where(spot > 0.15, spot, 0.0)  # the tail below the threshold (0.12 up) is the plate
    det = detect_blobs(img, DetectorSettings(wing_px=0))
    b = _one(det)
    own = img > det.threshold
    wgt = np.where(own, img - 0.05, 0.0)
    uc, vc = (wgt * x).sum() / wgt.sum(), (wgt * y).sum() / wgt.sum()
    assert b.area_px == own.sum()
    # the detector's pixels and weights are float32: measured errors 3.8e-9 px (centroid),
    # 2e-8 (flux, sigma), 3.5e-9 (peak), 1.5e-8 (background) relative; 3x allowed
    np.testing.assert_allclose(b.centroid, [uc, vc], rtol=0, atol=1.2e-8)
    assert b.flux == pytest.approx(wgt.sum(), rel=6e-8)
    spread = (own * ((x - uc) ** 2 + (y - vc) ** 2)).sum()
    assert b.sigma_px == pytest.approx(det.noise_sigma * math.sqrt(spread / 2) / wgt.sum(), rel=6e-8)
    assert b.peak == pytest.approx(img.max(), rel=1.1e-8) and b.background == pytest.approx(0.05, rel=4.5e-8)


def test_a_partly_flat_spot_gets_the_documented_share_of_the_edge_jitter():
    """A clipped Gaussian (flat above 0.5 of its height): the plateau is
    clip(((f - g) / (1 - g) - 1/4) / (1/2), 0, 1) with f the share of its pixels above 80 %
    of its height, g = ln(1/0.8) / ln(1/tau), tau its threshold's height over its peak's."""
    h, w = 64, 80
    y, x = np.mgrid[:h, :w].astype(float)
    bg, amp = 0.05, 0.9
    spot = amp * np.exp(-((x - 40.2) ** 2 + (y - 30.4) ** 2) / (2 * 2.2**2))
    img = bg + np.where(spot > 0.15, np.minimum(spot, 0.45), 0.0)  # the tail below the threshold is the plate
    det = detect_blobs(img, DetectorSettings(wing_px=0))
    b = _one(det)
    own = img > det.threshold
    top = img[own].max()
    tau = (det.threshold - bg) / (top - bg)
    f = (img[own] >= bg + 0.8 * (top - bg)).mean()
    g = math.log(1 / 0.8) / math.log(1 / tau)
    plateau = min(max(((f - g) / (1 - g) - 0.25) / 0.5, 0.0), 1.0)
    assert 0.1 < plateau < 0.9  # a partial plateau: the formula's middle
    wgt = np.where(own, img - bg, 0.0)
    uc, vc = (wgt * x).sum() / wgt.sum(), (wgt * y).sum() / wgt.sum()
    spread = (own * ((x - uc) ** 2 + (y - vc) ** 2)).sum()
    r_eq = math.sqrt(own.sum() / math.pi)
    want = math.sqrt(det.noise_sigma**2 * spread / 2 / wgt.sum() ** 2 + plateau / 12 / (math.pi * r_eq))
    assert b.sigma_px == pytest.approx(want, rel=4e-9)  # float32 pixels: 1.3e-9 measured, 3x allowed


@pytest.mark.parametrize("ring, local", [(7, False), (8, True)])
def test_local_background_from_eight_free_pixels_around_the_blob_up(ring, local):
    """wing_px=0: a blob's patch is its bounding box. A 5x5 blob with notches (its corners
    and edge midpoints) that glow at 60, below the threshold: 7 of them are too few for a
    local level, the frame's plate (40) is subtracted; from 8 their mean is."""
    img = _frame()
    img[30:35, 50:55] = LEVEL
    notches = [(0, 0), (0, 4), (4, 0), (4, 4), (0, 2), (2, 0), (4, 2), (2, 4)][:ring]
    for dy, dx in notches:
        img[30 + dy, 50 + dx] = 60
    b = _one(detect_blobs(img, DetectorSettings(wing_px=0)))
    assert b.area_px == 25 - ring
    bg = 60 if local else BG
    assert b.background == bg / 255
    assert b.flux == pytest.approx(b.area_px * (LEVEL - bg) / 255, rel=1e-12)


def test_a_blob_on_a_glow_subtracts_the_glow():
    """A flat disc on a 20 x 20 glow at 60 (below the threshold 70.6), on the plate at 40:
    the free pixels around it (many more than 8) are the glow, its level is subtracted."""
    img = _frame()
    img[40:60, 60:80] = 60
    mask = _ellipse(img.shape, 70.2, 50.3, 3.4, 3.4)
    img[mask] = LEVEL
    b = _one(detect_blobs(img))
    assert b.background == 60 / 255
    assert b.flux == pytest.approx(mask.sum() * (LEVEL - 60) / 255, rel=1e-12)


def test_a_saturated_core_is_counted_and_the_saturation_level_is_98_percent():
    img = _frame()
    disc = _ellipse(img.shape, 60.4, 40.5, 5.2, 5.2)
    core = _ellipse(img.shape, 60.4, 40.5, 2.6, 2.6)
    img[disc] = 200
    img[core] = 250  # 250 >= 0.98 * 255 = 249.9
    b = _one(detect_blobs(img))
    assert b.saturated_fraction == core.sum() / disc.sum() and b.peak == 250 / 255
    img[core] = 249  # below the saturation level
    assert _one(detect_blobs(img)).saturated_fraction == 0.0


def test_a_float_blob_whose_peak_is_just_below_the_saturation_level_has_no_saturated_pixels():
    """saturation_level 0.95: a float32 blob peaking at float32(0.95) = 0.94999999 is below
    it (nothing saturated), one peaking at the next float32 up is saturated there."""
    img = np.full((40, 40), 0.1, np.float32)
    img[18:23, 18:23] = 0.6
    below = np.float32(0.95)
    assert float(below) < 0.95
    img[20, 20] = below
    settings = DetectorSettings(saturation_level=0.95)
    assert _one(detect_blobs(img, settings)).saturated_fraction == 0.0
    img[20, 20] = np.nextafter(below, np.float32(1))
    assert _one(detect_blobs(img, settings)).saturated_fraction == 1 / 25


@pytest.mark.parametrize("axis", [0, 1])
def test_a_saturated_core_off_centre_along_either_axis_is_a_glint(axis):
    """A disc of radius 5 whose saturated 2x2 core sits 3.5 px off its centre along u or v:
    beyond half the equivalent radius (r_eq = 5): rejected; the same core at the centre
    (offset 0.5 px) is an LED."""
    img = _frame()
    disc = _ellipse(img.shape, 60.0, 40.0, 5.0, 5.0)
    img[disc] = 150
    glint = img.copy()
    du, dv = (3, 0) if axis == 0 else (0, 3)
    glint[40 + dv : 42 + dv, 60 + du : 62 + du] = 255
    det = detect_blobs(glint)
    assert det.blobs == [] and det.n_components == 1 and det.n_rejected == 1
    img[40:42, 60:62] = 255
    assert _one(detect_blobs(img)).saturated_fraction == 4 / disc.sum()


def test_a_small_blob_with_its_saturated_pixels_near_its_centroid_is_an_led():
    """A 3x3 blob (r_eq = sqrt(9 / pi) = 1.69, so the limit is 0.85 px) whose three
    saturated pixels average to v = 10.67, 0.58 px from its centroid (v = 11.25, its bright
    bottom row pulls it down): within the limit, an LED."""
    img = _frame(40, 40)
    img[10, 20:23] = (75, 255, 75)
    img[11, 20:23] = (255, 75, 255)
    img[12, 20:23] = 249
    w = img[10:13, 20:23].astype(float) - BG
    vc = (w.sum(axis=1) * [10, 11, 12]).sum() / w.sum()
    b = _one(detect_blobs(img))
    np.testing.assert_allclose(b.centroid, [21.0, vc], rtol=0, atol=1e-12)
    assert abs(vc - 32 / 3) < 0.5 * math.sqrt(9 / math.pi) < abs(vc - 10)
    assert b.saturated_fraction == 3 / 9


@pytest.mark.parametrize("top", [71, 80])
def test_a_flat_blob_close_to_the_threshold_gets_no_edge_jitter(top):
    """Flatness is judged only where the threshold is below 3/4 of the blob's height above
    the plate: a flat square 31 or 40 counts above the plate with a threshold 30 counts up
    (tau = 0.97, exactly 0.75) has only the noise term, summed over its pixels (wing_px=0)."""
    img = _frame()
    img[40:46, 60:66] = top
    det = detect_blobs(img, DetectorSettings(wing_px=0, min_contrast=30 / 255))
    assert det.threshold == (BG + 30) / 255
    ys, xs = np.mgrid[40:46, 60:66]
    spread = ((xs - 62.5) ** 2 + (ys - 42.5) ** 2).sum()
    flux = 36 * (top - BG) / 255
    b = _one(det)
    assert b.flux == pytest.approx(flux, rel=1e-12)
    assert b.sigma_px == pytest.approx(det.noise_sigma * math.sqrt(spread / 2) / flux, rel=1e-9)


def test_a_dim_float_blob_of_less_than_one_full_scale_pixel_of_light():
    """Flux 4 x 0.15 = 0.6 of a saturated pixel: still an LED."""
    img = np.full((40, 40), 0.1)
    img[20:22, 20:22] = 0.25
    b = _one(detect_blobs(img))
    assert b.flux == pytest.approx(0.6, rel=1.2e-7) and b.area_px == 4  # float32 weights: 4e-8 measured, 3x
    np.testing.assert_allclose(b.centroid, [20.5, 20.5], rtol=0, atol=1e-12)


def test_a_blob_of_8_pixels_is_not_judged_by_its_saturated_pixels():
    """A 2x4 blob saturated at one corner, 1.6 px from its centroid (half its equivalent
    radius is 0.8 px): too small to tell a glint from an LED, it is kept."""
    img = _frame(40, 40)
    img[10:12, 20:24] = 150
    img[10, 20] = 255
    b = _one(detect_blobs(img))
    assert b.area_px == 8 and b.saturated_fraction == 1 / 8


# -- shape limits at their boundaries -----------------------------------------------------


@pytest.mark.parametrize("a, b, angle", [(6.0, 2.5, 0.0), (6.0, 2.5, np.pi / 2), (5.5, 2.2, 0.6), (4.0, 1.6, -1.1)])
def test_elongation_is_the_root_of_the_principal_variance_ratio(a, b, angle):
    img = _frame()
    mask = _ellipse(img.shape, 80.3, 60.4, a, b, angle)
    img[mask] = LEVEL
    _, lmin, lmax = _moments_by_hand(mask)
    elong = math.sqrt(lmax / lmin)
    fill = mask.sum() / (4 * math.pi * math.sqrt(lmin * lmax))
    got = detect_blobs(img, DetectorSettings(max_elongation=10.0, min_fill=0.1))
    assert _one(got).elongation == pytest.approx(elong, rel=1e-9)
    # the limits at the blob's own elongation and fill, one part in 1e6 either side
    assert len(detect_blobs(img, DetectorSettings(max_elongation=elong * (1 + 1e-6), min_fill=0.1)).blobs) == 1
    assert detect_blobs(img, DetectorSettings(max_elongation=elong * (1 - 1e-6), min_fill=0.1)).blobs == []
    assert len(detect_blobs(img, DetectorSettings(max_elongation=10.0, min_fill=fill * (1 - 1e-6))).blobs) == 1
    assert detect_blobs(img, DetectorSettings(max_elongation=10.0, min_fill=fill * (1 + 1e-6))).blobs == []


def test_shape_is_judged_from_nine_pixels_up():
    """A straight line of 8 pixels is kept (too few pixels to judge), one of 9 is not."""
    img = _frame()
    img[20, 10:18] = LEVEL
    img[60, 10:19] = LEVEL
    det = detect_blobs(img)
    assert [b.area_px for b in det.blobs] == [8] and det.n_components == 2 and det.n_rejected == 1


def test_area_limits_are_inclusive():
    img = _frame()
    img[20:23, 20:23] = LEVEL  # 9 px
    img[60:64, 60:64] = LEVEL  # 16 px
    areas = lambda s: sorted(b.area_px for b in detect_blobs(img, s).blobs)  # noqa: E731
    assert areas(DetectorSettings(min_area_px=9, max_area_px=16)) == [9, 16]
    assert areas(DetectorSettings(min_area_px=10, max_area_px=16)) == [16]
    assert areas(DetectorSettings(min_area_px=9, max_area_px=15)) == [9]


# -- many blobs: connected components and the blob count limit ----------------------------


def _random_specks(rng, h, w, n, level=LEVEL):
    img = np.full((h, w), BG, np.uint8)
    for _ in range(n):
        y, x = rng.integers(0, h), rng.integers(0, w)
        dy, dx = rng.integers(1, 5, 2)
        img[y : y + dy, x : x + dx] = level
        if rng.random() < 0.5:  # a hook, so components are not boxes
            img[y + dy - 1 : y + dy + 2, max(x - 2, 0) : x + 1] = level
    return img


@pytest.mark.parametrize("seed", range(6))
def test_components_are_scipys_8_connected_components(seed):
    """Dense random specks and hooks (many share cells and overlapping boxes of the cell
    groups): the components found and the blobs' areas and centroids (flat, so the pixels'
    mean) are those of SciPy's 8-connected labelling of the pixels above threshold."""
    rng = np.random.default_rng(seed)
    h, w = 150, 203  # not whole 8-pixel cells
    img = _random_specks(rng, h, w, 120)
    lab, n = ndimage.label(img > THR8, structure=np.ones((3, 3)))
    settings = DetectorSettings(min_area_px=1, max_area_px=10_000, max_elongation=1e6, min_fill=1e-6, max_blobs=10_000)
    det = detect_blobs(img, settings)
    assert det.n_components == n
    idx = np.arange(1, n + 1)
    areas = ndimage.sum(np.ones_like(lab), lab, idx)
    cents = np.array(ndimage.center_of_mass(np.ones_like(lab), lab, idx))[:, ::-1]
    want = sorted(zip(areas.astype(int), *cents.T))
    got = sorted((b.area_px, *b.centroid) for b in det.blobs)
    assert len(got) == n - det.n_rejected
    # every blob is one of SciPy's components (a rejected one, flux 0 beside another, is
    # left out: the specks touching others' wings count their neighbours as plate)
    for a, u, v in got:
        assert any(a == wa and abs(u - wu) < 1e-9 and abs(v - wv) < 1e-9 for wa, wu, wv in want), (a, u, v)
    assert det.n_rejected == 0


def test_a_component_inside_the_box_of_another_group_is_found_once():
    """An L-shaped streak (cells of one group) whose bounding box holds a square two empty
    cells away from the L's own cells (another group): two components, the square's blob
    once, the streak rejected (too elongated)."""
    img = _frame()
    img[10:60, 10:12] = LEVEL  # the L's upright ...
    img[58:60, 10:70] = LEVEL  # ... and its foot
    img[20:23, 50:53] = LEVEL  # a square up in the L's box
    lab, n = ndimage.label(img > THR8, structure=np.ones((3, 3)))
    assert n == 2
    det = detect_blobs(img)
    assert det.n_components == 2 and det.n_rejected == 1
    b = _one(det)
    assert b.area_px == 9 and np.allclose(b.centroid, [51, 21], rtol=0, atol=1e-12)


def test_blobs_come_group_by_group():
    """Components are listed by groups of touching 8x8 cells (in the scan order of their
    first cells), then in scan order within a group: a disc A (rows 2-22) and a square C
    (rows 20-22) in cells touching A's come before a square B far right on row 11."""
    img = np.full((64, 160), BG, np.uint8)
    img[_ellipse(img.shape, 12.0, 12.0, 10.0, 10.0)] = LEVEL  # A: cells 0-2 across and down
    img[20:23, 25:28] = LEVEL  # C: cell column 3, row 2, beside A's cells
    img[10:13, 120:123] = LEVEL  # B
    det = detect_blobs(img)
    np.testing.assert_allclose([b.centroid for b in det.blobs], [[12, 12], [26, 21], [121, 11]], rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_sparse_components_are_scipys_8_connected_components(seed):
    """A few specks and hooks (mostly alone in their groups, some in others' boxes)."""
    rng = np.random.default_rng(100 + seed)
    img = _random_specks(rng, 150, 203, 14)
    lab, n = ndimage.label(img > THR8, structure=np.ones((3, 3)))
    det = detect_blobs(img, DetectorSettings(min_area_px=1, max_area_px=10_000, max_elongation=1e6, min_fill=1e-6))
    assert det.n_components == n
    idx = np.arange(1, n + 1)
    areas = ndimage.sum(np.ones_like(lab), lab, idx).astype(int)
    cents = np.array(ndimage.center_of_mass(np.ones_like(lab), lab, idx))[:, ::-1]
    got = sorted((b.area_px, *np.round(b.centroid, 9)) for b in det.blobs)
    assert got == sorted(zip(areas, *np.round(cents, 9).T))


@pytest.mark.parametrize("h, w", [(481, 545), (512, 511)])
def test_more_than_65535_components_are_labelled_with_32_bit_labels(h, w):
    """Single lit pixels on every other row and column: ceil(h/2) ceil(w/2) components (241 x
    273 = 65793 and 256 x 256 = 65536), the most an image of that size holds, a few more than
    16-bit labels hold (the odd row count and the 65536th label are the edge cases)."""
    img = np.full((h, w), BG, np.uint8)
    img[::2, ::2] = LEVEL
    det = detect_blobs(img, DetectorSettings(sample_step_px=2))  # samples (odd, odd) and (odd, even): plate
    assert det.background == BG / 255
    n = ((h + 1) // 2) * ((w + 1) // 2)
    assert n > 65535 and det.n_components == n and det.blobs == [] and det.n_rejected == n


def test_beyond_max_blobs_the_brightest_are_kept():
    img = np.full((200, 260), BG, np.uint8)
    levels = np.arange(20) * 5 + 120  # 20 squares, all of 9 px, brighter and brighter
    for i, lv in enumerate(levels):
        y, x = 20 + 40 * (i // 5), 20 + 50 * (i % 5)
        img[y : y + 3, x : x + 3] = lv
    det = detect_blobs(img)
    assert det.n_components == 20 and det.n_rejected == 0  # none rejected, 4 left out
    assert det.notes == ["20 blobs, kept the 16 brightest"]
    np.testing.assert_allclose([b.flux for b in det.blobs], 9 * (levels[::-1][:16] - BG) / 255, rtol=1e-12)
    det = detect_blobs(img, DetectorSettings(max_blobs=20))
    assert len(det.blobs) == 20 and det.notes == [] and det.n_rejected == 0
    img[20:23, 20:23] = BG  # 19 left: with max_blobs=19 all are kept, no note
    det = detect_blobs(img, DetectorSettings(max_blobs=19))
    assert len(det.blobs) == 19 and det.notes == []


def test_seventeen_blobs_are_cut_to_the_default_sixteen():
    img = np.full((200, 260), BG, np.uint8)
    for i in range(17):
        y, x = 20 + 40 * (i // 5), 20 + 50 * (i % 5)
        img[y : y + 3, x : x + 3] = 120 + 5 * i
    det = detect_blobs(img)
    assert len(det.blobs) == 16 and det.notes == ["17 blobs, kept the 16 brightest"]
    assert min(b.peak for b in det.blobs) == 125 / 255  # the dimmest (120) went


# -- regions of interest, channels and bad input ------------------------------------------


def test_roi_is_clipped_to_the_image_and_reported():
    img = _frame()
    img[50:53, 100:103] = LEVEL
    det = detect_blobs(img, roi=(90.4, -7, 500, 60.6))
    assert det.roi == (90, 0, 160, 61)
    np.testing.assert_allclose(_one(det).centroid, [101, 51], rtol=0, atol=1e-12)


@pytest.mark.parametrize("roi", [(0, 100, 160, 103), (0, 0, 3, 120), (157, 0, 400, 120), (20, 117, 80, 300)])
def test_roi_narrower_than_4_pixels_inside_the_image_is_refused(roi):
    with pytest.raises(InvalidInputError, match="does not overlap the 160 x 120 image"):
        detect_blobs(_frame(), roi=roi)


@pytest.mark.parametrize("roi", [(0, 100, 160, 104), (20, 60, 24, 64), (156, 0, 160, 120)])
def test_the_smallest_regions_of_interest_are_searched(roi):
    """Regions of interest from 4 x 4 pixels up are accepted, so they are searched (the
    background and noise sampled within them), not an IndexError from an empty sample."""
    det = detect_blobs(_frame(), roi=roi)
    assert det.roi == roi and det.background == BG / 255 and det.noise_sigma == 0.5 / 255 and det.blobs == []


def test_a_strip_of_seven_rows_finds_its_blob():
    img = _frame()
    img[30:33, 25:28] = LEVEL
    det = detect_blobs(img, roi=(0, 28, 160, 35))
    assert det.background == BG / 255
    np.testing.assert_allclose(_one(det).centroid, [26, 31], rtol=0, atol=1e-12)


def test_a_sample_step_beyond_the_image_samples_what_there_is():
    """sample_step_px=20 on an 8 x 8 image (the sample would start at row 10): the step
    is cut to what the image holds."""
    img = np.full((8, 8), BG, np.uint8)
    img[1:4, 1:4] = LEVEL  # the sample, (6, 6) and its neighbour (6, 7), is plate
    det = detect_blobs(img, DetectorSettings(sample_step_px=20))
    assert det.background == BG / 255 and _one(det).area_px == 9


def test_colour_channels_and_their_combinations():
    rgb = np.zeros((40, 50, 4), np.uint8)
    rgb[..., 3] = 255  # RGBA: alpha is never searched
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 10, 20, 30
    for name, want in (("red", 10), ("green", 20), ("blue", 30), ("max", 30)):
        gray, full = brightness(rgb, name)
        assert full == 255.0 and gray.shape == (40, 50) and np.all(gray == want), name
    gray, full = brightness(rgb, "mean")
    assert gray.dtype == np.float32 and gray.shape == (40, 50) and np.all(gray == 20) and full == 1.0
    gray, full = brightness(rgb[..., :3].astype(np.uint16) * 257, "green")
    assert full == 65535.0 and np.all(gray == 20 * 257)


def test_an_image_of_8_by_8_pixels_is_searched_and_7_rows_are_too_few():
    assert detect_blobs(np.zeros((8, 8), np.uint8)).blobs == []
    for shape in ((7, 8), (8, 7)):
        with pytest.raises(InvalidInputError, match="too small"):
            detect_blobs(np.zeros(shape, np.uint8))


@pytest.mark.parametrize("image, message", [
    (np.zeros((20, 20), np.int16), "dtype must be uint8, uint16, float32 or float64, got int16"),
    (np.zeros((20, 20, 2)), r"shape \(H, W\), \(H, W, 3\) or \(H, W, 4\), got \(20, 20, 2\)"),
    (np.zeros((20, 20, 3, 1)), "got \\(20, 20, 3, 1\\)"),
    (np.full((20, 20), np.inf), "non-finite"),
    ([[0.0] * 20] * 20, "NumPy array, got list"),
])
def test_bad_images_are_refused_with_their_reason(image, message):
    with pytest.raises(InvalidInputError, match=message):
        detect_blobs(image)


@pytest.mark.parametrize("name", ["k_sigma", "min_contrast", "max_elongation", "min_fill", "saturation_level",
                                  "max_saturated_offset"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_settings_refuse_non_positive_or_non_finite_limits(name, value):
    with pytest.raises(InvalidInputError, match=f"DetectorSettings.{name} must be positive and finite"):
        DetectorSettings(**{name: value})


@pytest.mark.parametrize("kw", [dict(max_blobs=0), dict(sample_step_px=0), dict(wing_px=-1), dict(wing_px=9)])
def test_settings_refuse_counts_out_of_range(kw):
    with pytest.raises(InvalidInputError, match="max_blobs and sample_step_px must be >= 1, wing_px in"):
        DetectorSettings(**kw)


def test_settings_at_the_ends_of_their_ranges_are_accepted():
    DetectorSettings(max_blobs=1, sample_step_px=1, wing_px=0, min_area_px=1, max_area_px=1)
    DetectorSettings(wing_px=8)
    with pytest.raises(InvalidInputError, match="1 <= min_area_px <= max_area_px, got 0, 5"):
        DetectorSettings(min_area_px=0, max_area_px=5)
    with pytest.raises(InvalidInputError, match="channel must be one of red, green, blue, max, mean; got 'ir'"):
        DetectorSettings(channel="ir")


def test_the_cached_pixel_monomials_are_read_only_and_right():
    """The moments' monomials are cached across frames: a caller writing into one would
    corrupt every later frame's moments, so they are read-only."""
    m = _monomials(3, 4)
    y, x = np.mgrid[:3, :4].reshape(2, -1)
    np.testing.assert_array_equal(m, np.stack([np.ones(12), x, y, x * x, y * y, x * y], axis=1))
    with pytest.raises(ValueError):
        m[0, 0] = 2.0
    assert not _monomials(100, 50).flags.writeable  # built afresh beyond 4096 pixels


def test_wide_wings_and_a_step_of_one_still_measure_a_flat_disc():
    """wing_px=8 (the widest) and every pixel sampled: the same area, centroid and flux."""
    img = _frame()
    mask = _ellipse(img.shape, 70.6, 50.2, 3.3, 3.3)
    img[mask] = LEVEL
    (uc, vc), _, _ = _moments_by_hand(mask)
    b = _one(detect_blobs(img, DetectorSettings(wing_px=8, sample_step_px=1)))
    assert b.area_px == mask.sum() and b.flux == pytest.approx(mask.sum() * (LEVEL - BG) / 255, rel=1e-12)
    np.testing.assert_allclose(b.centroid, [uc, vc], rtol=0, atol=1e-9)
