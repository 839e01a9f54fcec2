"""Calibration files round-trip, and corrupt, foreign or other-version files are clear errors."""

import json

import numpy as np
import pytest

from psvs_sim.calibration.files import load_psvs_calibration, save_psvs_calibration
from psvs_sim.errors import FileFormatError
from psvs_sim.experiments.stereo.calibrate import load_rig_calibration, save_rig_calibration
from psvs_sim.experiments.stereo.rig import StereoRigConfig


def test_rig_calibration_round_trips(tmp_path):
    cfg = StereoRigConfig.realistic()
    path = save_rig_calibration(tmp_path / "rig.json", cfg, {"n_views_stereo": 12})
    back = load_rig_calibration(path)
    for name in ("K_left", "K_right", "T_rig_left", "T_rig_right", "T_flange_rig"):
        assert np.allclose(getattr(back, name), getattr(cfg, name), atol=1e-12), name
    doc = json.loads(path.read_text())
    assert doc["schema_version"] == 1 and doc["rig"]["T_rig_right_R_t_mm"][9] == pytest.approx(50.3)


def test_psvs_calibration_round_trips(tmp_path):
    from psvs_sim.optics.config import PSVSConfig

    cfg = PSVSConfig().replace(baseline_m=0.1003, principal_point_px=(321.0, 238.5))
    assert load_psvs_calibration(save_psvs_calibration(tmp_path / "p.json", cfg, {})) == cfg


def test_bad_calibration_files_are_named(tmp_path):
    good = save_rig_calibration(tmp_path / "rig.json", StereoRigConfig.ideal(), {})
    doc = json.loads(good.read_text())
    (tmp_path / "corrupt.json").write_text(good.read_text()[:50])
    with pytest.raises(FileFormatError, match="not valid JSON"):
        load_rig_calibration(tmp_path / "corrupt.json")
    (tmp_path / "v9.json").write_text(json.dumps({**doc, "schema_version": 9}))
    with pytest.raises(FileFormatError, match="schema_version' is 9"):
        load_rig_calibration(tmp_path / "v9.json")
    with pytest.raises(FileFormatError, match="must be 'psvs_sim.psvs_calibration'"):
        load_psvs_calibration(good)
    broken = {**doc, "rig": {**doc["rig"], "K_left_px": [[1, 2], [3, 4]]}}
    (tmp_path / "k.json").write_text(json.dumps(broken))
    with pytest.raises(FileFormatError, match="K_left"):
        load_rig_calibration(tmp_path / "k.json")
    del broken["rig"]
    (tmp_path / "m.json").write_text(json.dumps(broken))
    with pytest.raises(FileFormatError, match="missing field 'rig'"):
        load_rig_calibration(tmp_path / "m.json")
    with pytest.raises(FileFormatError, match="no such file"):
        load_rig_calibration(tmp_path / "nope.json")
