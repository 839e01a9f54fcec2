"""The pipeline's own bookkeeping: the stage timings it reports (against a scripted clock, so
that each figure is a known difference of two readings), the blobs it makes of bare pixels,
the tracker's region of interest, and the size it says a wrong image has."""

import re

import numpy as np
import pytest
from led_scenes import facing_views
from led_synth import spot_image

from psvs_sim.errors import InvalidInputError
from psvs_sim.optics import PSVSConfig
from psvs_sim.perception import pipeline
from psvs_sim.perception.detection import Blob
from psvs_sim.perception.pipeline import LedTracker, estimate_from_pixels

CFG = PSVSConfig()


class ScriptedClock:
    """``perf_counter`` reading 2^k / 64 s at its k-th call (k = 0, 1, ...): every difference of
    two readings is exact and tells which two they were."""

    def __init__(self):
        self.k = -1

    def perf_counter(self) -> float:
        self.k += 1
        return 2.0**self.k / 64


def _reading(k: int) -> float:
    return 2.0**k / 64


def test_each_stage_reports_its_own_time_in_milliseconds(monkeypatch):
    left, right = facing_views(CFG)
    image = spot_image(np.vstack([left, right]), amplitude=0.6)
    clock = ScriptedClock()
    monkeypatch.setattr(pipeline, "time", clock)
    # process: reading 0 starts the total; 1-2 bracket the detection, 3-4 the matching; 5 ends
    res = LedTracker(CFG).process(image)
    assert res.found
    assert res.timing_ms == {"detect_ms": (_reading(2) - _reading(1)) * 1e3,
                             "match_pose_ms": (_reading(4) - _reading(3)) * 1e3,
                             "total_ms": (_reading(5) - _reading(0)) * 1e3}
    assert res.timing_ms["detect_ms"] == 31.25  # 2/64 s
    # from pixels: 0 starts the total, 1-2 the matching, 3 ends; and the same for given blobs
    for run in (lambda: estimate_from_pixels(CFG, np.vstack([left, right]), sigma_px=0.05),
                lambda: LedTracker(CFG).process_blobs(np.vstack([left, right]), sigma_px=0.05)):
        clock.k = -1
        res = run()
        assert res.found
        assert res.timing_ms == {"match_pose_ms": (_reading(2) - _reading(1)) * 1e3,
                                 "total_ms": (_reading(3) - _reading(0)) * 1e3}


def test_a_search_that_falls_back_to_the_full_frame_times_both_and_reports_the_second(monkeypatch):
    left, right = facing_views(CFG)
    tracker = LedTracker(CFG)
    assert tracker.process(spot_image(np.vstack([left, right]), amplitude=0.6)).found
    far_left, far_right = facing_views(CFG, (0.0, 0.05, 0.55))  # the lower LEDs below the ROI of the first frame
    clock = ScriptedClock()
    monkeypatch.setattr(pipeline, "time", clock)
    res = tracker.process(spot_image(np.vstack([far_left, far_right]), amplitude=0.6))
    assert res.found
    # 1-4: the ROI's search (nothing found), 5-8: the full frame's, 9: the end
    assert res.timing_ms == {"detect_ms": (_reading(6) - _reading(5)) * 1e3,
                             "match_pose_ms": (_reading(8) - _reading(7)) * 1e3,
                             "total_ms": (_reading(9) - _reading(0)) * 1e3}


def test_bare_pixels_make_blobs_with_no_pixels_behind_them():
    left, right = facing_views(CFG)
    pixels = np.vstack([left, right])
    res = estimate_from_pixels(CFG, pixels, sigma_px=[0.05, 0.06, 0.07, 0.08, 0.09, 0.1])
    assert res.found and len(res.blobs) == 6
    for b, uv, s in zip(res.blobs, pixels, [0.05, 0.06, 0.07, 0.08, 0.09, 0.1]):
        assert np.array_equal(b.centroid, uv) and b.sigma_px == s
        assert (b.area_px, b.bbox, b.saturated_fraction, b.elongation) == (0, (0, 0, 0, 0), 0.0, 1.0)
        assert np.isnan(b.flux) and np.isnan(b.peak) and np.isnan(b.background)


def test_the_roi_is_the_leds_box_grown_by_the_margin_and_half_a_triangle_clipped_to_the_image():
    """LedTracker's rule: the box of the six LEDs grown on each side by ``roi_margin_px`` plus
    half the larger view's triangle extent (per axis), out to whole pixels, inside the image."""
    for margin in (None, 5.5, 150.0):
        left, right = facing_views(CFG)
        tracker = LedTracker(CFG) if margin is None else LedTracker(CFG, roi_margin_px=margin)
        margin = 24.0 if margin is None else margin  # the documented default
        res = tracker.process(spot_image(np.vstack([left, right]), amplitude=0.6))
        assert res.found
        uv = np.vstack([res.uv_left, res.uv_right])
        half = 0.5 * np.maximum(res.uv_left.max(0) - res.uv_left.min(0), res.uv_right.max(0) - res.uv_right.min(0))
        x0, y0 = (int(np.floor(v)) for v in uv.min(0) - margin - half)
        x1, y1 = (int(np.ceil(v)) for v in uv.max(0) + margin + half)
        want = (max(x0, 0), max(y0, 0), min(x1, CFG.width_px), min(y1, CFG.height_px))
        assert tracker.roi == want
        if margin > 100:  # beyond the image on every side: clipped there
            assert x0 < 0 and y0 < 0 and x1 > CFG.width_px and y1 > CFG.height_px
            assert want == (0, 0, CFG.width_px, CFG.height_px)
        else:
            assert want[2] < CFG.width_px and want[3] < CFG.height_px and want[0] > 0 and want[1] > 0


@pytest.mark.parametrize("shape,said", [((100, 200), "image is 200 x 100 pixels"),
                                        ((480, 320, 3), "image is 320 x 480 pixels"),
                                        ((480,), "image is of shape (480,)"), ((), "image is of shape ()")])
def test_a_wrong_image_size_is_said_width_by_height(shape, said):
    with pytest.raises(InvalidInputError, match=re.escape(f"{said}, the configuration expects 640 x 480")):
        LedTracker(CFG).process(np.zeros(shape, np.uint8))


def test_the_range_hint_of_a_16_bit_image_is_added_to_the_reason_it_was_lost():
    left, right = facing_views(CFG)
    as16 = spot_image(np.vstack([left, right]), amplitude=0.6).astype(np.uint16)  # 8-bit values, 16-bit type
    reason = LedTracker(CFG).process(as16).reason
    lost, _, hint = reason.partition("; ")
    assert "blob" in lost and "uint16" not in lost  # why the search failed, then the hint
    assert hint == (f"the uint16 image only reaches {int(as16.max())} of 65535: an 8-bit image stored as 16 bits? "
                    "(convert it to uint8, or scale it to the 16-bit range)")


def test_the_default_centroid_noise_is_a_tenth_of_a_pixel():
    left, right = facing_views(CFG)
    default = estimate_from_pixels(CFG, np.vstack([left, right]))
    given = estimate_from_pixels(CFG, np.vstack([left, right]), sigma_px=0.1)
    assert [b.sigma_px for b in default.blobs] == [0.1] * 6
    assert np.array_equal(default.covariance, given.covariance)


def test_without_a_target_the_led_pixels_are_nan_in_the_target_s_shape():
    left, right = facing_views(CFG)
    res = estimate_from_pixels(CFG, np.vstack([left[:2], right[:2]]), sigma_px=0.05)
    assert res.status == "partial" and res.side_lengths_m is None
    for uv in (res.uv_left, res.uv_right):
        assert uv.shape == (3, 2) and np.isnan(uv).all()


def _blob(uv, flux=10.0, area=12):
    return Blob(centroid=np.asarray(uv, float), area_px=area, flux=flux, peak=0.5, saturated_fraction=0.0,
                sigma_px=0.05, background=0.01, elongation=1.0, bbox=(0, 0, 4, 4))


def test_detected_blobs_much_larger_or_brighter_than_the_others_are_reported_as_merged():
    """Two pairs and a left-view blob without its right partner: partial; the same blob with
    the area or the flux of two LEDs (over 1.6 x the median) is two LEDs merged, as when the
    views overlap; blobs without pixels behind them (area 0) are never judged."""
    left, right = facing_views(CFG)
    pts = [left[0], left[1], left[2], right[0], right[1]]
    assert LedTracker(CFG).process_blobs([_blob(p) for p in pts]).status == "partial"
    for big in ({"area": 30}, {"flux": 25.0}):
        blobs = [_blob(p) for p in pts]
        blobs[2] = _blob(pts[2], **big)
        res = LedTracker(CFG).process_blobs(blobs)
        assert (res.status, res.reason) == ("ambiguous", "blob(s) [2] look like merged LEDs (views overlapping)")
    blobs = [_blob(p, area=0) for p in pts]
    blobs[2] = _blob(pts[2], flux=25.0, area=0)
    assert LedTracker(CFG).process_blobs(blobs).status == "partial"


def test_the_range_hint_is_for_16_bit_images_that_never_pass_255():
    for top, hinted in ((255, True), (256, False)):
        image = np.zeros((CFG.height_px, CFG.width_px), np.uint16)
        image[7, 9] = top  # one dim pixel: no LED at the 16-bit scale
        res = LedTracker(CFG).process(image)
        assert res.status == "lost" and ("stored as 16 bits" in res.reason) == hinted
