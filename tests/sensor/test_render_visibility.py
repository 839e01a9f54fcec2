"""Issue 18, defect 7: render.json's LED visibility follows what is drawn; absurd distances refused."""

import json
import warnings

import cv2
import numpy as np
import pytest

from psvs_sim.cli import main
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.perception.pipeline import LedTracker


def _render(tmp_path, *pose):
    out = tmp_path / "r"
    assert main(["render", "--out", str(out), "--no-noise", *pose]) == 0
    doc = json.loads((out / "render.json").read_text())
    visible = np.array([doc["leds_visible"]["left"], doc["leds_visible"]["right"]])
    return visible, cv2.imread(str(out / "complex.png"), cv2.IMREAD_UNCHANGED)


@pytest.mark.parametrize("pose,drawn", [
    (["--distance", "550"], True),
    (["--tob-pose", "0,0,600,180,0,0"], False),  # the LEDs face away: the image's maximum was 5 DN
    (["--distance", "60000"], False),  # 60 m: a 5 mm LED is 0.07 px on the sensor
])
def test_visibility_follows_the_image(tmp_path, capsys, pose, drawn):
    visible, image = _render(tmp_path, *pose)
    # The independent truth: perception on the complex image, and its brightness.
    res = LedTracker(PSVSConfig()).process(image)
    assert visible.all() == drawn and visible.any() == drawn
    assert (res.status == "found") == drawn
    if not drawn:
        assert image.max() < 0.12 * 255 + np.median(image)  # nothing the detector would take for an LED
        assert "not visible" in capsys.readouterr().err


@pytest.mark.parametrize("pose", [["--distance", "1e9"], ["--tob-pose", "0,0,1e300,0,0,0"], ["--tob-pose", "1e6,0,1e5,0,0,0"]])
def test_absurd_distances_are_refused(tmp_path, capsys, pose):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["render", "--out", str(tmp_path / "r"), *pose]) == 2
    assert not caught  # no overflow warning on the way
    assert "far clipping plane" in capsys.readouterr().err and not (tmp_path / "r").exists()
