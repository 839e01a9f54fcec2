"""Bad input to the pipeline: a clear PsvsSimError or a 'lost' result, never an exception
from inside NumPy or OpenCV."""

from dataclasses import dataclass

import numpy as np
import pytest

from psvs_sim.errors import ConfigError, InvalidInputError
from psvs_sim.optics import PSVSConfig
from psvs_sim.perception.pipeline import LedTracker, estimate_from_pixels

CFG = PSVSConfig()


@pytest.mark.parametrize(
    "image, message",
    [
        (np.zeros((480, 640), np.int64), "dtype"),
        (np.zeros((480, 640), np.complex64), "dtype"),
        (np.zeros((240, 320), np.uint8), "640 x 480"),
        (np.zeros((480, 640, 5), np.uint8), "shape"),
        (np.zeros((0,), np.uint8), r"image is of shape \(0,\)"),
        (np.full((480, 640), np.inf, np.float32), "non-finite"),
        ("image.png", "NumPy array"),
        (None, "NumPy array"),
    ],
)
def test_bad_images_raise_clear_errors(image, message):
    with pytest.raises(InvalidInputError, match=message):
        LedTracker(CFG).process(image)


@pytest.mark.parametrize("value", [0, 255])
def test_blank_and_saturated_images_are_lost(value):
    for img in (np.full((480, 640), value, np.uint8), np.full((480, 640, 3), value, np.uint8), np.full((480, 640), value / 255, np.float32)):
        res = LedTracker(CFG).process(img)
        assert res.status == "lost" and res.T_cam_tob is None
    if value == 255:
        assert "saturated" in res.reason


@dataclass(frozen=True)
class _Config:
    """A configuration object built by hand, bypassing PSVSConfig's own validation."""

    K: np.ndarray
    f_px: float = 1627.6
    baseline_m: float = 0.1
    width_px: int = 640
    height_px: int = 480


@pytest.mark.parametrize(
    "cfg",
    [
        _Config(K=np.array([[np.nan, 0, 319.5], [0, 1627.6, 239.5], [0, 0, 1]])),
        _Config(K=np.eye(3), f_px=float("nan")),
        _Config(K=np.eye(3), baseline_m=0.0),
        _Config(K=np.eye(2)),
        object(),
    ],
)
def test_bad_configurations_raise_config_errors(cfg):
    with pytest.raises(ConfigError):
        LedTracker(cfg)
    with pytest.raises(ConfigError):
        estimate_from_pixels(cfg, np.zeros((6, 2)))


def test_psvs_config_refuses_nan():
    with pytest.raises(ConfigError):
        PSVSConfig(baseline_m=float("nan"))


@pytest.mark.parametrize(
    "pixels, sigma",
    [(np.zeros((6, 3)), 0.1), (np.zeros((6, 1)), 0.1), (np.zeros((3, 3, 2)), 0.1), (np.full((6, 2), np.inf), 0.1), (np.zeros((6, 2)), -1.0),
     (np.zeros((6, 2)), float("nan")), ("six points", 0.1)],
)
def test_bad_pixels_raise(pixels, sigma):
    with pytest.raises(InvalidInputError):
        estimate_from_pixels(CFG, pixels, sigma)


def test_unseen_leds_as_nan_rows_are_dropped():
    res = estimate_from_pixels(CFG, np.full((2, 3, 2), np.nan))
    assert res.status == "lost" and res.blobs == []
