"""A scenario whose true PSVS is built (non-zero tolerances): perception believes its drawing
(the paper's equations) or the model of a calibration file of it; v1 files read as drawn."""

import json

import numpy as np
import pytest

from psvs_sim.calibration import built_psvs as bp
from psvs_sim.calibration.files import save_psvs_calibration
from psvs_sim.errors import ConfigError, FileFormatError
from psvs_sim.geometry import invert_pose, transform_points
from psvs_sim.optics import PSVSConfig, project_exact
from psvs_sim.optics.config import TOLERANCES
from psvs_sim.perception.pipeline import estimate_from_pixels
from psvs_sim.perception.two_view import CalibratedPSVS
from psvs_sim.scenario import Scenario, load_scenario


def _write(path, record, version=2):
    path.write_text(json.dumps({"schema": "psvs_sim.scenario", "schema_version": version, "units": {}, "scenario": record}))
    return path


def _goal_distance_error_mm(scenario, belief) -> float:
    """Error of the TOB's distance at the goal, from the true PSVS's exact pixels (the
    distance, not the position: the calibrated camera frame is the drawn left view's, a
    little turned from the true camera's by the tilts, which the hand-eye calibration of a
    rendered calibration takes out and these projected views do not model)."""
    true = scenario.true_config()
    T = scenario.T_cam_tob_desired
    uv = project_exact(true, transform_points(T, scenario.target.led_positions())).uv
    res = estimate_from_pixels(belief, uv, sigma_px=0.05, target=scenario.target)
    assert res.found
    return float(abs(np.linalg.norm(res.T_cam_tob[:3, 3]) - np.linalg.norm(T[:3, 3])) * 1e3)


@pytest.fixture(scope="module")
def calibration_file(tmp_path_factory):
    """A calibration of the realistic PSVS from 150 projected views (as in tests/calibration)."""
    truth = PSVSConfig.realistic()
    cal = bp.calibrate_from_views(bp.projected_views(truth, bp.BUILT_BOARD, bp.BUILT_VIEWS, seed=1), truth.nominal())
    folder = tmp_path_factory.mktemp("cal")
    return save_psvs_calibration(folder / "cal.json", cal.model, cal.report(), paper=cal.paper)


def test_a_v1_file_reads_as_a_psvs_drawn_and_believed_as_drawn(tmp_path):
    s = load_scenario("paradigm1")
    d = s.to_dict()
    d["psvs"] = {k: v for k, v in d["psvs"].items() if k not in TOLERANCES}
    del d["belief"]["psvs_calibration"]
    assert Scenario.load(_write(tmp_path / "v1.json", d, version=1)) == s
    with pytest.raises(FileFormatError, match=r"scenario.psvs is missing .*mirror2_tilt_rad"):  # v2 needs every field
        Scenario.load(_write(tmp_path / "v2.json", d))


def test_a_built_truth_is_believed_as_drawn():
    """paradigm1_built: the world renders the built PSVS, perception gets its drawing, which
    errs by over a millimetre at the goal (550 mm)."""
    s = load_scenario("paradigm1_built")
    true, belief = s.true_config(), s.belief_config()
    assert not true.is_ideal and belief.is_ideal and belief == true.nominal()
    assert np.array_equal(belief.T_flange_cam, true.T_flange_cam)
    assert _goal_distance_error_mm(s, belief) > 1.0


def test_a_calibration_file_is_the_belief(tmp_path, calibration_file):
    """``belief.psvs_calibration``: the calibrated general model, mounted as the aimed truth
    is, measures the goal's distance within 0.05 mm (measured 0.001 mm) where the drawing
    errs by over 1 mm (measured 1.44 mm); the fast sensor of the session perceives with it."""
    from psvs_sim.sim.session import build_session

    d = load_scenario("paradigm1_built").to_dict()
    d["belief"]["psvs_calibration"] = "cal.json"
    (tmp_path / "cal.json").write_bytes(calibration_file.read_bytes())
    s = Scenario.load(_write(tmp_path / "s.json", d))
    assert s.belief.psvs_calibration == str((tmp_path / "cal.json").resolve())
    assert Scenario.load(s.save(tmp_path / "copy.json")) == s
    belief = s.belief_config()
    assert isinstance(belief, CalibratedPSVS)
    true = s.true_config()  # aimed: the calibrated camera frame turns with the camera
    assert np.allclose(invert_pose(true.T_flange_cam) @ belief.T_flange_cam,
                       invert_pose(s.psvs.T_flange_cam) @ CalibratedPSVS.from_dict(
                           json.loads(calibration_file.read_text())["general"]).T_flange_cam, atol=1e-12)
    assert _goal_distance_error_mm(s, belief) < 0.05 < 1.0 < _goal_distance_error_mm(s, s.replace(belief={"psvs_calibration": None})
                                                                              .belief_config())
    session = build_session(s)
    try:
        assert session.sensor.belief is session.belief_config and isinstance(session.belief_config, CalibratedPSVS)
    finally:
        session.close()


def test_a_calibration_belief_refuses_errors_and_another_psvs(tmp_path, calibration_file):
    d = load_scenario("paradigm1_built").to_dict()
    d["belief"] = {**d["belief"], "psvs_calibration": str(calibration_file), "baseline_error_mm": 1.0}
    with pytest.raises(ConfigError, match=r"belief\.baseline_error_mm must then be zero"):
        Scenario.from_dict(d)
    d["belief"]["baseline_error_mm"] = 0.0
    d["psvs"]["baseline_m"] = 0.15
    with pytest.raises(ConfigError, match=r"belief\.psvs_calibration: .*another PSVS: its baseline_m"):
        Scenario.from_dict(d)
    d["belief"]["psvs_calibration"] = str(tmp_path / "missing.json")
    with pytest.raises(ConfigError, match=r"belief\.psvs_calibration"):
        Scenario.from_dict(d)
