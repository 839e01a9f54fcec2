"""Pure optics of the biprism: Sellmeier N-BK7, the vector ray trace against an independent
scalar trace, the total-internal-reflection band and the binocular region (thesis Sec. 3.7)."""

import numpy as np
import pytest
from prism_scalar import exit_ray, theta_tir

from psvs_sim.errors import ConfigError, InvalidInputError
from psvs_sim.experiments.prism.geometry import (binocular_interval, critical_angle, exit_angle, half_intervals,
                                     parallel_exit_angle, tir_band_internal, tir_half_angle_air)
from psvs_sim.experiments.prism.glass import sellmeier_index
from psvs_sim.experiments.prism.trace import LEFT, MISSED, OK, RIGHT, TIR, PrismConfig, trace


def fan(thetas):
    th = np.asarray(thetas, dtype=float)
    return np.column_stack([np.sin(th), np.zeros_like(th), np.cos(th)])


def test_sellmeier_nbk7_matches_schott_catalogue():
    # SCHOTT catalogue: n_d (587.56 nm) 1.51680, n_F (486.13) 1.52238, n_C (656.27) 1.51432
    assert sellmeier_index("N-BK7", 587.56e-9) == pytest.approx(1.51680, abs=2e-5)
    assert sellmeier_index("N-BK7", 486.13e-9) == pytest.approx(1.52238, abs=2e-5)
    assert sellmeier_index("N-BK7", 656.27e-9) == pytest.approx(1.51432, abs=2e-5)
    with pytest.raises(InvalidInputError, match="wavelength_m"):
        sellmeier_index("N-BK7", 5e-6)
    with pytest.raises(ConfigError, match="unknown glass"):
        PrismConfig(material="unobtainium")


def test_tir_band_is_the_thesis_3_2_degrees():
    # thesis: beta_c = asin(1/1.5) = 41.8 deg, 45 - 41.8 = 3.2 deg of field lost next to the apex
    assert np.degrees(critical_angle(1.5)) == pytest.approx(41.81, abs=0.01)
    assert np.degrees(tir_band_internal(1.5, np.radians(45))) == pytest.approx(3.19, abs=0.01)


@pytest.mark.parametrize("material", [1.5, "N-BK7"])
@pytest.mark.parametrize("lam", [465e-9, 630e-9])
def test_trace_loses_exactly_the_tir_band(material, lam):
    cfg = PrismConfig(material=material)
    n = cfg.index(lam)
    th = tir_half_angle_air(n, cfg.alpha)
    assert th == pytest.approx(theta_tir(n, cfg.alpha), rel=1e-12)
    res = trace(cfg, fan([th - 1e-5, th + 1e-5, -th + 1e-5, -th - 1e-5, 0.0]), lam)
    assert list(res.status) == [TIR, OK, TIR, OK, TIR]
    assert list(res.half[[1, 3]]) == [RIGHT, LEFT]


def test_vector_trace_matches_scalar_trace():
    cfg = PrismConfig()
    lam = 530e-9
    n = cfg.index(lam)
    th = np.radians(np.linspace(6.0, 31.0, 26))
    res = trace(cfg, fan(th), lam)
    assert np.all(res.status == OK) and np.all(res.half == RIGHT)
    x2, z2, phi = exit_ray(th, n, cfg.alpha, cfg.base_distance_m, cfg.base_width_m)
    np.testing.assert_allclose(res.origin[:, 0], x2, atol=1e-12)
    np.testing.assert_allclose(res.origin[:, 2], z2, atol=1e-12)
    np.testing.assert_allclose(np.arctan2(res.direction[:, 0], res.direction[:, 2]), phi, atol=1e-12)
    np.testing.assert_allclose(exit_angle(th, n, cfg.alpha), phi, atol=1e-12)
    # symmetric prism: the left half is the mirror image, and the right half is bent toward -x
    resl = trace(cfg, fan(-th), lam)
    np.testing.assert_allclose(resl.direction[:, 0], -res.direction[:, 0], atol=1e-12)
    assert np.all(phi < th)


def test_dispersion_bends_blue_more():
    cfg = PrismConfig()
    r = fan([np.radians(20)])
    blue, red = trace(cfg, r, 465e-9).direction[0], trace(cfg, r, 630e-9).direction[0]
    assert np.arctan2(blue[0], blue[2]) < np.arctan2(red[0], red[2])


def test_grazing_ray_leaves_along_the_leg():
    # the largest deviation: a ray just outside the TIR band leaves at alpha - 90 deg (thesis: 45 deg)
    cfg = PrismConfig(material=1.5)
    res = trace(cfg, fan([tir_half_angle_air(1.5, cfg.alpha) + 1e-9]), 550e-9)
    assert np.degrees(np.arctan2(res.direction[0, 0], res.direction[0, 2])) == pytest.approx(-45.0, abs=0.02)


def test_rays_outside_the_prism_are_vignetted():
    cfg = PrismConfig(base_width_m=0.004)
    assert trace(cfg, fan([np.radians(30)]), 550e-9).status[0] == MISSED


def test_binocular_region_wide_lens_grows_like_region_2():
    # The Pi camera (62.2 deg) is wider than the parallel-exit field: its edge rays diverge
    cfg = PrismConfig()
    lam = 587.6e-9
    n = cfg.index(lam)
    hf = np.radians(31.1)
    assert hf > parallel_exit_angle(n, cfg.alpha)
    x2, z2, phi = exit_ray(hf, n, cfg.alpha, cfg.base_distance_m, cfg.base_width_m)
    for z in (0.6, 0.9, 1.2):
        lo, hi = binocular_interval(cfg, z, hf, lam)
        assert hi == pytest.approx(x2 + (z - z2) * np.tan(phi), abs=1e-6)  # bounded by the edge ray
        assert lo == pytest.approx(-hi, abs=1e-9)
    # the two halves' fields: from the grazing ray at -45 deg to the edge ray
    iv = half_intervals(cfg, 1.0, hf, lam)
    assert iv[RIGHT][0] < -0.9 and iv[LEFT][1] > 0.9


def test_binocular_region_narrow_lens_closes_at_the_zero_disparity_point():
    cfg = PrismConfig()
    lam = 587.6e-9
    n = cfg.index(lam)
    hf = np.radians(24.0)
    assert hf < parallel_exit_angle(n, cfg.alpha)
    x2, z2, phi = exit_ray(hf, n, cfg.alpha, cfg.base_distance_m, cfg.base_width_m)
    z_c = z2 - x2 / np.tan(phi)  # where the edge ray crosses the axis: point C of Fig. 3.6
    lo, hi = binocular_interval(cfg, 0.5 * z_c, hf, lam)
    assert hi - lo > 0
    w = binocular_interval(cfg, 0.999 * z_c, hf, lam)
    assert w[1] - w[0] < 2e-3 * z_c
    assert np.isnan(binocular_interval(cfg, 1.1 * z_c, hf, lam)[0])


def test_misaligned_prism_moves_the_split():
    lam = 550e-9
    th = np.radians(np.linspace(-10, 10, 2001))
    def split(cfg):
        res = trace(cfg, fan(th), lam)
        lost = res.status == TIR
        return np.degrees(th[lost].mean())
    assert split(PrismConfig()) == pytest.approx(0.0, abs=0.02)
    # TIR depends on the ray's angle to the faces, not on where it meets them: a prism moved
    # 1 mm sideways keeps its band (the thesis' rough placement is harmless), one turned by
    # 2 degrees about the apex direction (y) turns the band with it
    assert split(PrismConfig(offset_m=(0.001, 0.0, 0.0))) == pytest.approx(0.0, abs=0.05)
    assert split(PrismConfig(tilt_deg=(0.0, 2.0, 0.0))) == pytest.approx(2.0, abs=0.1)


def test_config_errors():
    with pytest.raises(ConfigError, match="angle_deg"):
        PrismConfig(angle_deg=80)
    with pytest.raises(ConfigError, match="base_distance_m"):
        PrismConfig(base_distance_m=-1)
    with pytest.raises(ConfigError, match="index"):
        PrismConfig(material=0.9)


def test_sensor_config_and_illumination_errors():
    from psvs_sim.experiments.prism.spectra import Illumination
    from psvs_sim.experiments.prism.views import PrismSensorConfig, virtual_views

    with pytest.raises(ConfigError, match="sensor size"):
        PrismSensorConfig(width=8)
    with pytest.raises(ConfigError, match="hfov_deg"):
        PrismSensorConfig(hfov_deg=170)
    with pytest.raises(ConfigError, match="band must be one of"):
        Illumination.band("ultraviolet")
    with pytest.raises(ConfigError, match="peak_nm"):
        Illumination.band("red", 900.0)
    with pytest.raises(ConfigError, match="fewer than 100 pixels"):
        virtual_views(PrismSensorConfig(64, 48, prism=PrismConfig(offset_m=(0.03, 0.0, 0.0))))
