"""Issue 18, defect 12: the README's statuses for blobs without pairs, and the range hint of an
8-bit image stored as 16 bits."""

import numpy as np
from led_scenes import facing_views
from led_synth import spot_image

from psvs_sim.optics import PSVSConfig
from psvs_sim.perception.pipeline import LedTracker, estimate_from_pixels

CFG = PSVSConfig()


def test_blobs_without_a_pair_are_lost_one_or_two_pairs_partial():
    # six blobs on six different rows: no two on a common epipolar line (README: "no pair ... lost")
    rows = np.array([[100.0 + 70 * k, 40.0 + 75 * k] for k in range(6)])
    res = estimate_from_pixels(CFG, rows, sigma_px=0.05)
    assert res.status == "lost" and "no pair" in res.reason
    left, right = facing_views(CFG)
    for n in (1, 2):  # README: "one or two pairs give partial"
        res = estimate_from_pixels(CFG, np.vstack([left[:n], right[:n]]), sigma_px=0.05)
        assert res.status == "partial" and len(res.unlabelled_pairs) == n and f"{n} LED(s) paired" in res.reason
    assert estimate_from_pixels(CFG, np.vstack([left, right]), sigma_px=0.05).status == "found"


def test_an_8_bit_image_stored_as_16_bits_says_its_range():
    left, right = facing_views(CFG)
    img8 = spot_image(np.vstack([left, right]), amplitude=0.6)
    assert LedTracker(CFG).process(img8).status == "found"
    as16 = img8.astype(np.uint16)  # the same values in a 16-bit container: LEDs at 153 of 65535
    res = LedTracker(CFG).process(as16)
    assert res.status == "lost"
    assert f"only reaches {int(img8.max())} of 65535" in res.reason and "8-bit image stored as 16 bits" in res.reason
    scaled = LedTracker(CFG).process(as16 * 257)  # scaled to the 16-bit range: found, no hint
    assert scaled.status == "found" and "65535" not in (scaled.reason or "")
