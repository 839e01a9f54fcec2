"""Fig. 18 machinery: circle measurement on rendered images, against the known pattern."""

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.stereo import fig18
from psvs_sim.experiments.stereo.rig import StereoRigConfig


def test_disc_widths_are_blur_robust():
    import cv2

    # A uniform disc of diameter 8 px, supersampled 8x, then blurred as the sensor does.
    big = np.zeros((480, 640), np.float32)
    cv2.circle(big, (320, 240), 32, 200.0, -1)
    img = cv2.resize(big, (80, 60), interpolation=cv2.INTER_AREA)  # big pixel x -> (x + 0.5) / 8 - 0.5
    img = cv2.GaussianBlur(img, (0, 0), 0.5) + 5.0
    (u, v, w), = fig18.circle_blobs(img)
    assert w == pytest.approx(2 * np.sqrt((big > 0).sum() / np.pi) / 8, rel=0.005)  # the rasterised disc's size
    assert (u, v) == pytest.approx((320.5 / 8 - 0.5, 240.5 / 8 - 0.5), abs=0.02)


#: Bounds on |error| (%) per system and distance: (depth, centre distance, diameter), about 3x
#: what these fixed, seeded scenes measure (in brackets); the diameter grows with distance as
#: the circles shrink to a few pixels (README, Fig. 18).
BOUNDS_PCT = {
    ("ideal", 700): (0.03, 0.04, 1.0),  # (0.0087, 0.0136, 0.33)
    ("ideal", 1500): (0.1, 0.015, 1.5),  # (0.042, 0.0045, 0.49)
    ("realistic", 700): (0.016, 0.08, 0.9),  # (0.0051, 0.027, 0.30)
    ("realistic", 1500): (0.045, 0.04, 1.6),  # (0.0149, 0.0128, 0.54)
    ("psvs", 600): (0.004, 0.15, 0.6),  # (0.0012, 0.0495, 0.19)
    ("psvs", 1800): (0.055, 0.11, 3.0),  # (0.0185, 0.035, 2.20)
}


def _check(name, rows):
    for r in rows:
        depth, centre, diameter = BOUNDS_PCT[(name, round(r["distance_mm"]))]
        assert abs(r["depth_error_pct"]) < depth, (name, r)
        assert abs(r["centre_distance_error_pct"]) < centre, (name, r)
        assert abs(r["diameter_error_pct"]) < diameter, (name, r)


@pytest.mark.parametrize("make", [StereoRigConfig.ideal, StereoRigConfig.realistic])
def test_rig_with_its_true_model_measures_the_pattern(make):
    rig = make()
    m = fig18.sweep_rig(rig, rig, [0.7, 1.5])
    _check(make.__name__, fig18.error_rows("rig", m))
    # The realistic rig used as an ideal one (imperfections ignored) is visibly wrong.
    if make is StereoRigConfig.realistic:
        bad = fig18.error_rows("naive", fig18.sweep_rig(rig, StereoRigConfig.ideal(), [1.5]))[0]
        assert abs(bad["depth_error_pct"]) > 0.5


def test_psvs_with_its_true_model_measures_the_pattern():
    from psvs_sim.optics.config import PSVSConfig

    cfg = PSVSConfig()
    rows = fig18.error_rows("psvs", fig18.sweep_psvs(cfg, cfg, [0.6, 1.8]))
    _check("psvs", rows)
    s = fig18.summary(rows)["psvs"]
    assert s["distances_measured_mm"] == [600.0, 1800.0]


def test_pattern_out_of_view_is_reported_not_raised():
    rig = StereoRigConfig.ideal()
    m = fig18.sweep_rig(rig, rig, [0.25])[0]
    assert np.isnan(m.depth_m) and "circles" in m.note
    row = fig18.error_rows("rig", [m])[0]
    assert row["depth_error_mm"] is None and row["note"]
    with pytest.raises(InvalidInputError, match="found 0 circles"):
        fig18.blob_grid(np.zeros((480, 640), np.uint8), fig18.PATTERN)
