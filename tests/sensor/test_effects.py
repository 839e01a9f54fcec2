"""Sensor effects against their analytic statistics."""

import numpy as np
import pytest

from psvs_sim.errors import ConfigError
from psvs_sim.sensor.effects import SensorEffects


def test_noiseless_changes_nothing():
    img = np.arange(48, dtype=np.float32).reshape(6, 8)
    fx = SensorEffects.noiseless()
    assert fx.is_noiseless and not SensorEffects().is_noiseless
    assert np.array_equal(fx.apply(img, np.random.default_rng(0)), img)


def test_noise_variance_is_read_plus_shot_noise():
    fx = SensorEffects(read_noise_dn=1.5, electrons_per_dn=25.0, gain=1.0, blur_sigma_px=0.0, ambient_dn=0.0)
    level = 100.0
    out = fx.apply(np.full((400, 400), level, np.float32), np.random.default_rng(3))
    expected_var = 1.5**2 + level / 25.0  # read^2 + signal / (electrons per DN)
    assert out.mean() == pytest.approx(level, abs=0.02)
    assert out.var() == pytest.approx(expected_var, rel=0.02)


def test_gain_ambient_and_blur():
    fx = SensorEffects(read_noise_dn=0.0, electrons_per_dn=None, gain=2.0, blur_sigma_px=1.2, ambient_dn=3.0)
    img = np.zeros((41, 41), np.float32)
    img[20, 20] = 100.0
    out = fx.apply(img, np.random.default_rng(0))
    # Blur keeps the energy and the centroid; gain scales after the ambient light is added.
    assert (out - 6.0).sum() == pytest.approx(200.0, rel=1e-4)
    v, u = np.mgrid[:41, :41]
    w = out - 6.0
    assert (w * u).sum() / w.sum() == pytest.approx(20.0, abs=1e-4)
    # A Gaussian PSF of sigma s puts 1 / (2 pi s^2) of the energy in the central pixel (approx.).
    assert w[20, 20] / 200.0 == pytest.approx(1 / (2 * np.pi * 1.2**2), rel=0.08)


def test_seeded_noise_is_reproducible():
    img = np.full((20, 20), 50.0, np.float32)
    a = SensorEffects().apply(img, np.random.default_rng(7))
    b = SensorEffects().apply(img, np.random.default_rng(7))
    assert np.array_equal(a, b) and not np.array_equal(a, SensorEffects().apply(img, np.random.default_rng(8)))


@pytest.mark.parametrize("kw", [dict(read_noise_dn=-1), dict(gain=0), dict(electrons_per_dn=0), dict(blur_sigma_px=float("nan"))])
def test_bad_effects_are_named(kw):
    with pytest.raises(ConfigError, match=list(kw)[0]):
        SensorEffects(**kw)


def test_quantised_image_is_the_rounded_saturated_float_image():
    # to_uint8 = np.rint (ties to even) and clip of apply(), for the same generator state.
    fx = SensorEffects(read_noise_dn=3.0, electrons_per_dn=20.0, gain=1.3, blur_sigma_px=0.8, ambient_dn=4.0)
    img = np.random.default_rng(1).uniform(-10, 300, (60, 80)).astype(np.float32)
    img[:, :20], img[:, -20:] = -40.0, 400.0  # beyond both ends of the 8-bit range
    expected = np.clip(np.rint(fx.apply(img, np.random.default_rng(5))), 0, 255).astype(np.uint8)
    kept = img.copy()
    out = fx.to_uint8(img, np.random.default_rng(5))
    assert out.dtype == np.uint8 and out.shape == img.shape
    assert np.array_equal(out, expected) and np.array_equal(img, kept)  # the input is left alone by default
    assert out.min() == 0 and out.max() == 255  # both ends saturate
    halves = np.array([[-0.5, 0.5, 1.5, 2.5, 254.5, 255.5, 1e4, -7.0]], np.float32)
    assert SensorEffects.noiseless().to_uint8(halves, None).tolist() == [[0, 0, 2, 2, 254, 255, 255, 0]]


@pytest.mark.parametrize("level", [5.0, 60.0, 200.0])
def test_quantised_flat_field_variance_is_read_shot_and_quantisation_noise(level):
    fx = SensorEffects(read_noise_dn=1.0, electrons_per_dn=40.0, gain=1.0, blur_sigma_px=0.5, ambient_dn=2.0)
    out = fx.to_uint8(np.full((480, 640), level, np.float32), np.random.default_rng(11)).astype(float)
    signal = level + 2.0  # the ambient light is added before the blur, which keeps a flat field flat
    assert out.mean() == pytest.approx(signal, abs=0.02)
    # Uniform quantisation adds 1/12 DN^2 (the noise, >= 1 DN, spreads values over several codes).
    assert out.var() == pytest.approx(1.0 + signal / 40.0 + 1 / 12, rel=0.03)


def test_noise_is_white_and_gaussian():
    fx = SensorEffects(read_noise_dn=2.0, electrons_per_dn=None, gain=1.0, blur_sigma_px=0.7, ambient_dn=0.0)
    z = fx.apply(np.zeros((600, 600), np.float32), np.random.default_rng(2)).astype(float) / 2.0
    # Noise comes after the blur: neighbouring pixels are independent.
    assert abs(np.corrcoef(z[:, :-1].ravel(), z[:, 1:].ravel())[0, 1]) < 0.01
    assert abs(np.corrcoef(z[:-1].ravel(), z[1:].ravel())[0, 1]) < 0.01
    assert z.var() == pytest.approx(1.0, rel=0.01)
    assert np.mean(z**4) / np.mean(z**2) ** 2 == pytest.approx(3.0, abs=0.05)  # Gaussian kurtosis
    assert np.mean(np.abs(z) > 2.0) == pytest.approx(0.0455, abs=0.002)
    assert np.mean(np.abs(z) > 3.0) == pytest.approx(0.0027, abs=0.0004)


def test_every_channel_gets_every_effect():
    fx = SensorEffects(read_noise_dn=1.0, electrons_per_dn=10.0, gain=2.0, blur_sigma_px=0.0, ambient_dn=3.0)
    img = np.zeros((300, 300, 3), np.float32)
    img[..., 1] = 20.0
    out = fx.apply(img, np.random.default_rng(4)).astype(float)
    for c, level in enumerate((0.0, 20.0, 0.0)):
        signal = 2.0 * (level + 3.0)
        assert out[..., c].mean() == pytest.approx(signal, abs=0.05)
        assert out[..., c].var() == pytest.approx(1.0 + signal / 10.0, rel=0.04)
    assert abs(np.corrcoef(out[..., 0].ravel(), out[..., 2].ravel())[0, 1]) < 0.02  # channels draw their own noise


def test_the_generator_passed_in_is_the_only_source_of_randomness():
    import cv2

    img = np.full((40, 50), 80.0, np.float32)
    rng = np.random.default_rng(9)
    first = SensorEffects().to_uint8(img, rng)
    second = SensorEffects().to_uint8(img, rng)
    assert not np.array_equal(first, second)  # the generator moves on: a new noise field per image
    cv2.setRNGSeed(12345)  # OpenCV's own generator state does not matter
    again = np.random.default_rng(9)
    assert np.array_equal(SensorEffects().to_uint8(img, again), first)
    assert np.array_equal(SensorEffects().to_uint8(img, again), second)


@pytest.mark.parametrize("fx, channels", [(SensorEffects(), 1), (SensorEffects(electrons_per_dn=None, read_noise_dn=2.0), 1),
                                          (SensorEffects(), 3)])
def test_a_field_drawn_on_another_thread_quantises_to_the_same_image(fx, channels):
    from concurrent.futures import ThreadPoolExecutor

    shape = (30, 40, channels) if channels > 1 else (30, 40)
    img = np.random.default_rng(5).uniform(0, 300, shape).astype(np.float32)
    want = fx.to_uint8(img, np.random.default_rng(11))
    drawn = np.random.default_rng(11)
    seed = fx.noise_seed(drawn)
    with ThreadPoolExecutor(1) as pool:
        field = pool.submit(fx.noise_field, seed, np.empty((30, 40 * channels), np.float32)).result()
    assert np.array_equal(fx.quantise(img, field), want)
    one_draw = np.random.default_rng(11)
    one_draw.integers(1, 2**31)
    assert drawn.bit_generator.state == one_draw.bit_generator.state  # the seed is all an image draws


def test_quantise_names_a_missing_or_wrong_noise_field():
    from psvs_sim.errors import InvalidInputError

    img = np.full((6, 8), 50.0, np.float32)
    with pytest.raises(InvalidInputError, match=r"float32 noise field of shape \(6, 8\).*got None"):
        SensorEffects().quantise(img, None)
    with pytest.raises(InvalidInputError, match=r"got float64 \(6, 8\)"):
        SensorEffects().quantise(img, np.zeros((6, 8)))
    with pytest.raises(InvalidInputError, match=r"shape \(6, 24\).*got float32 \(6, 8\)"):
        SensorEffects().quantise(np.zeros((6, 8, 3), np.float32), np.zeros((6, 8), np.float32))
    quiet = SensorEffects(read_noise_dn=0.0, electrons_per_dn=None)
    with pytest.raises(InvalidInputError, match="no noise field"):
        quiet.quantise(img, np.zeros((6, 8), np.float32))
    assert np.array_equal(quiet.quantise(img, None), quiet.to_uint8(img, np.random.default_rng(0)))
