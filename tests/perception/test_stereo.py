"""Pair geometry (perception.stereo): the configuration checks and their messages, what is
remembered per configuration, the disparity range of a depth range against f B / (Z + B/2),
and a pair's covariance against J diag(var) J^T."""

import gc
from types import SimpleNamespace

import numpy as np
import pytest

from psvs_sim.errors import ConfigError
from psvs_sim.optics import PSVSConfig, project_exact, project_pinhole
from psvs_sim.perception import stereo
from psvs_sim.perception.two_view import CalibratedPSVS

#: No plate, case 2: the virtual pinholes at (-+B/2, 0, -B/2), so on-axis disparity is f B / (Z + B/2).
NO_PLATE = PSVSConfig(plate_thickness_m=0.0)
#: A plate-free built PSVS (tilted mirrors, lens distortion): its calibrated model is exact.
THIN = PSVSConfig.realistic(plate_thickness_m=0.0, splitter_thickness_error_m=0.0)


def _duck(**change):
    """A duck-typed configuration with the fields perception reads, as the drawing's."""
    c = PSVSConfig()
    return SimpleNamespace(**{"K": c.K, "f_px": c.f_px, "baseline_m": c.baseline_m, "width_px": 640, "height_px": 480, **change})


def test_a_good_duck_typed_configuration_passes():
    assert stereo.check_config(_duck(width_px=8, height_px=8)) is None


@pytest.mark.parametrize("change, message", [
    ({"K": np.eye(2)}, "config.K must be a finite 3x3 intrinsic matrix"),
    ({"K": np.full((3, 3), np.nan)}, "config.K must be a finite 3x3 intrinsic matrix"),
    ({"f_px": 0.0}, "config.f_px must be positive and finite, got 0.0"),
    ({"f_px": np.inf}, "config.f_px must be positive and finite, got inf"),
    ({"baseline_m": -0.1}, "config.baseline_m must be positive and finite, got -0.1"),
    ({"baseline_m": np.nan}, "config.baseline_m must be positive and finite, got nan"),
    ({"height_px": 7}, r"config image size \(640, 7\) is too small"),
    ({"width_px": 7}, r"config image size \(7, 480\) is too small"),
    ({"f_px": "wide"}, r"config must be a PSVSConfig \(K, f_px, baseline_m, width_px, height_px\)"),
])
def test_a_bad_configuration_is_refused_and_named(change, message):
    with pytest.raises(ConfigError, match=message):
        stereo.check_config(_duck(**change))


def test_a_built_psvs_is_refused_with_its_tolerances_named():
    with pytest.raises(ConfigError, match=r"a built PSVS \(non-zero mirror2_tilt_rad\): give it a model"):
        stereo.check_config(PSVSConfig(mirror2_tilt_rad=(1e-3, 0.0)))


def test_a_configuration_lacking_a_field_is_refused():
    bare = _duck()
    del bare.baseline_m
    with pytest.raises(ConfigError, match="config must be a PSVSConfig .*baseline_m"):
        stereo.check_config(bare)


def test_values_are_remembered_per_configuration_and_forgotten_with_it():
    memo, calls = stereo._PerConfig(), []

    def compute():
        calls.append(1)
        return len(calls)

    a, b = PSVSConfig(), PSVSConfig()
    assert memo.get(a, "x", compute) == 1 and memo.get(a, "x", compute) == 1  # once per object and key
    assert memo.get(a, "y", compute) == 2 and memo.get(b, "x", compute) == 3  # an equal object is another
    del a
    gc.collect()
    assert set(memo._values) == {(id(b), "x")}
    duck = _duck()  # no weak references: computed each time, never held
    assert memo.get(duck, "x", compute) == 4 and memo.get(duck, "x", compute) == 5 and len(memo._values) == 1


def test_disparity_range_is_f_b_over_the_virtual_depth():
    """On-axis points at z_max and z_min: (f B / (z_max + B/2), f B / (z_min + B/2)), from
    the pinhole projection (to rounding, measured 1.1e-13 px), for the paper model and a
    calibrated one."""
    f, B = NO_PLATE.f_px, NO_PLATE.baseline_m
    want = (f * B / (2.0 + B / 2), f * B / (0.5 + B / 2))
    assert stereo.disparity_range(NO_PLATE, 0.5, 2.0) == pytest.approx(want, abs=4e-13)
    assert stereo.disparity_range(CalibratedPSVS.from_config(NO_PLATE), 0.5, 2.0) == pytest.approx(want, abs=4e-13)
    # A built PSVS's model (distortion: the disparity depends on the lateral position too)
    # against its exact, Snell-traced projection of the on-axis points (measured 3e-10 px).
    uv = project_exact(THIN, [[0.0, 0.0, 2.0], [0.0, 0.0, 0.5]]).uv
    assert stereo.disparity_range(CalibratedPSVS.from_config(THIN), 0.5, 2.0) == pytest.approx(tuple(uv[0, :, 0] - uv[1, :, 0]), abs=1e-9)


def test_triangulate_and_reproject_invert_each_other():
    """Case-2 pixels of known points give the points back (paper model and the calibrated
    model of the same PSVS), and the points' reprojections are the pinhole pixels (to
    rounding: measured 2.2e-16 m, 5.7e-14 px)."""
    P = np.array([[0.02, -0.03, 0.7], [-0.05, 0.04, 1.2]])
    uv = project_pinhole(NO_PLATE, P).uv
    for model in (NO_PLATE, CalibratedPSVS.from_config(NO_PLATE)):
        assert np.abs(stereo.triangulate(model, uv[0], uv[1]) - P).max() < 1e-15
        assert np.abs(stereo.reproject(model, P) - uv).max() < 2e-13
    assert stereo.triangulate(NO_PLATE, uv[0, 0], uv[1, 0]).shape == (1, 3)
    # A built PSVS: its exact pixels through its model (rectified views; measured 2.7e-12 m).
    uv = project_exact(THIN, P).uv
    assert np.abs(stereo.triangulate(CalibratedPSVS.from_config(THIN), uv[0], uv[1]) - P).max() < 1e-11


def test_pair_covariance_is_j_diag_j_transposed():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 4))
    cov = np.zeros((3, 3))
    stereo.pair_covariance(J, 0.04, 0.09, cov)
    assert np.abs(cov - J @ np.diag([0.04, 0.04, 0.09, 0.09]) @ J.T).max() < 1e-15  # rounding: measured 1.1e-16
