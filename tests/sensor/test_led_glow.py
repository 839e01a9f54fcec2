"""The TOB's LEDs render as their glow profile, below full scale, and the LED exposure
dims the lit scene but not the LEDs."""

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sensor.exposure import led_exposure_model
from psvs_sim.sensor.target_models import LED_PEAK, led_glow_profile


def _left_view(model, bench, config):
    with ComplexCamera(model, config, effects=SensorEffects.noiseless()) as cam:
        return cam.render(bench.data, views=True, tob="tob")


def test_led_renders_as_its_glow_profile_below_full_scale(bench, config):
    bench.place("tob", make_pose(t=[0.0, 0.0, 0.55]))
    try:
        frame = _left_view(bench.model, bench, config)
    finally:
        bench.park("tob")
    img = frame.left.astype(float)
    assert img.max() < 255  # no pixel clips: every one carries its share of the light
    u0, v0 = frame.leds.uv[0, 0]
    v, u = np.mgrid[: img.shape[0], : img.shape[1]]
    d = np.hypot(u - u0, v - v0)
    r_px = config.f_px * bench.led_target.led_radius_m / (0.55 - config.centres_m["left"][2])
    plate = np.median(img[(d > 1.3 * r_px) & (d < 2 * r_px)])
    near = d < 1.3 * r_px
    glow, f = img[near] - plate, led_glow_profile(d[near] / r_px)
    peak = (glow @ f) / (f @ f)
    # The rendered glow is the profile (MuJoCo's double blend of a transparent geom is
    # undone in the texture, target_models._add_led_glow): within a few % of the peak,
    # from 8-bit rounding and texture filtering, not the 1 - (1 - f)^2 of an uncorrected one.
    residual = glow / peak - f
    assert np.abs(residual).max() < 0.06 and np.sqrt((residual ** 2).mean()) < 0.02
    # The peak: LED_PEAK of full scale in the red channel, a little less in the luminance.
    assert 0.85 * LED_PEAK * 255 < peak < 255


def test_led_exposure_dims_the_lights_not_the_leds(bench, config):
    dim = led_exposure_model(bench.model, 0.001)
    assert np.allclose(dim.light_diffuse, 0.001 * bench.model.light_diffuse)
    assert np.allclose(dim.vis.headlight.ambient, 0.001 * np.asarray(bench.model.vis.headlight.ambient))
    assert bench.model.light_diffuse.max() > 0.1  # the original model is left alone
    bench.place("tob", make_pose(t=[0.0, 0.0, 0.55]))
    try:
        lit, dark = _left_view(bench.model, bench, config), _left_view(dim, bench, config)
    finally:
        bench.park("tob")
    v, u = np.mgrid[: lit.left.shape[0], : lit.left.shape[1]]
    plate = np.all([np.hypot(u - a, v - b) > 20 for a, b in lit.leds.uv[0]], axis=0) & (lit.left > 0)
    assert lit.left[plate].min() > 5 and dark.left[plate].max() == 0  # the lit plate goes black ...
    peak = np.unravel_index(np.argmax(lit.left), lit.left.shape)
    assert abs(int(dark.left[peak]) - int(lit.left[peak])) < 0.1 * lit.left[peak]  # ... the LEDs barely change
    for bad in (0.0, -1.0, 2.0, float("nan")):
        with pytest.raises(InvalidInputError, match="lit_scene_gain"):
            led_exposure_model(bench.model, bad)


def test_led_exposure_dims_the_sky_and_its_haze():
    import mujoco

    spec = mujoco.MjSpec()
    sky = spec.add_texture()
    sky.name, sky.type, sky.builtin = "sky", mujoco.mjtTexture.mjTEXTURE_SKYBOX, mujoco.mjtBuiltin.mjBUILTIN_FLAT
    sky.rgb1, sky.width, sky.height = [0.4, 0.6, 0.8], 8, 48
    model = spec.compile()
    dim = led_exposure_model(model, 0.1)
    assert model.tex_data.max() > 150
    np.testing.assert_array_equal(dim.tex_data, np.round(model.tex_data * 0.1).astype(np.uint8))
    # and the horizon haze MuJoCo blends over the sky, drawn unlit in vis.rgba.haze
    np.testing.assert_allclose(dim.vis.rgba.haze, np.r_[0.1 * model.vis.rgba.haze[:3], model.vis.rgba.haze[3]], rtol=1e-6)
    assert model.vis.rgba.haze[:3].min() > 0.5
