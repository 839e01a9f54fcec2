"""Rig geometry: exact projection, OpenCV-rectified reconstruction and seed 002's eq. (1)/(2)."""

import numpy as np
import pytest

from psvs_sim.errors import ConfigError, InvalidInputError
from psvs_sim.experiments.stereo.reconstruct import Rectification, reconstruct
from psvs_sim.experiments.stereo.rig import StereoRigConfig, depth_error, parallel_reconstruct


def _points(rng, n=20):
    return np.column_stack([rng.uniform(-0.2, 0.2, n), rng.uniform(-0.15, 0.15, n), rng.uniform(0.4, 2.0, n)])


@pytest.mark.parametrize("make", [StereoRigConfig.ideal, StereoRigConfig.realistic])
def test_project_then_reconstruct_round_trips(make):
    cfg = make()
    P = _points(np.random.default_rng(1))
    uvL, uvR = cfg.project(P)
    assert np.allclose(reconstruct(cfg, uvL, uvR), P, atol=1e-9)


def test_ideal_rig_obeys_eq1_by_hand():
    cfg = StereoRigConfig.ideal(baseline_m=0.1, focal_px=1000.0)
    # A point 1 m ahead on the rig axis: disparity f b / Z = 100 px, split evenly about cx.
    uvL, uvR = cfg.project(np.array([[0.05, 0.0, 1.0]]))
    assert np.allclose(uvL, [[319.5 + 50, 239.5]]) and np.allclose(uvR, [[319.5 - 50, 239.5]])
    P = parallel_reconstruct(uvL, uvR, 1000.0, 0.1, 319.5, 239.5)
    assert np.allclose(P, [[0.05, 0.0, 1.0]])
    assert Rectification.of(cfg).baseline_m == pytest.approx(0.1)


def test_realistic_rig_has_the_documented_imperfections():
    cfg = StereoRigConfig.realistic()
    assert cfg.K_right[0, 0] / cfg.K_left[0, 0] == pytest.approx(1.008)
    R = cfg.T_left_right[:3, :3]
    angle = np.degrees(np.arccos((np.trace(R) - 1) / 2))
    assert 0.2 < angle < 0.4
    # Ignoring the imperfections (eq. 1 with the nominal f, b) gives wrong depths at 1.9 m.
    uvL, uvR = cfg.project(np.array([[0.05, 0.0, 1.9]]))
    Z = parallel_reconstruct(uvL, uvR, cfg.K_left[0, 0], 0.1, cfg.K_left[0, 2], cfg.K_left[1, 2])[0, 2]
    assert abs(Z - 1.9) > 0.02  # 1.3 % here


def test_depth_error_eq2():
    assert depth_error(2.0, 877.68, 0.128) == pytest.approx(4.0 / (877.68 * 0.128))


def test_bad_configs_are_named():
    with pytest.raises(ConfigError, match="K_left"):
        StereoRigConfig.ideal().replace(K_left=np.eye(3) * -1)
    with pytest.raises(ConfigError, match="right camera must lie at \\+X"):
        cfg = StereoRigConfig.ideal()
        cfg.replace(T_rig_left=cfg.T_rig_right, T_rig_right=cfg.T_rig_left)
    with pytest.raises(InvalidInputError, match="disparity"):
        parallel_reconstruct([[10.0, 0]], [[20.0, 0]], 1000.0, 0.1, 0, 0)
