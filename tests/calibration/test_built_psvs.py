"""A built PSVS: the calibrated general model in perception, its calibration from corner
views (each tolerance recovered against its true value), and its calibration file."""

import json

import numpy as np
import pytest

from psvs_sim.calibration import built_psvs as bp
from psvs_sim.calibration.files import load_psvs_calibration, save_psvs_calibration
from psvs_sim.errors import ConfigError, FileFormatError
from psvs_sim.geometry import make_pose, rpy_to_matrix, transform_points
from psvs_sim.optics import PSVSConfig, project_exact
from psvs_sim.perception.pattern import measure_pattern
from psvs_sim.perception.pipeline import estimate_from_pixels
from psvs_sim.perception.stereo import triangulate
from psvs_sim.perception.two_view import GENERAL_MODEL, PAPER_MODEL, CalibratedPSVS
from psvs_sim.targets import LedTarget

#: The realistic PSVS without a plate: its virtual pinholes are then exact, so a perfect
#: calibration reproduces the exact projection to rounding.
THIN = PSVSConfig.realistic(plate_thickness_m=0.0, splitter_thickness_error_m=0.0)


def _poses(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield make_pose(rpy_to_matrix(*rng.uniform(-0.3, 0.3, 3)), [*rng.uniform(-0.05, 0.05, 2), rng.uniform(0.45, 1.3)])


def test_the_general_model_of_a_known_built_psvs_gives_the_exact_pose():
    """Perception with the exact two-view model of a plate-free built PSVS (tilted mirrors,
    distortion, sensor tilt): rectification, the paper's case-2 kernels in the rectified
    views, and the way back give every pose to 1e-9 from noise-free pixels; the paper's
    equations with the drawing err by millimetres (the tolerances' cost), and each result
    names its model."""
    model = CalibratedPSVS.from_config(THIN)
    worst_general, worst_nominal = 0.0, 0.0
    for T in _poses(20):
        uv = project_exact(THIN, transform_points(T, LedTarget().led_positions())).uv
        res = estimate_from_pixels(model, uv, sigma_px=0.05)
        assert res.status == "found" and res.model == GENERAL_MODEL
        worst_general = max(worst_general, np.abs(res.T_cam_tob - T).max())
        nominal = estimate_from_pixels(THIN.nominal(), uv, sigma_px=0.05)
        assert nominal.model == PAPER_MODEL
        if nominal.found:
            worst_nominal = max(worst_nominal, np.abs(nominal.T_cam_tob[:3, 3] - T[:3, 3]).max())
    assert worst_general < 1e-9
    assert worst_nominal > 2e-3  # measured: 4.3 mm of depth at 0.8 m, 17 mm at 1.3 m
    # Covariances come back to the camera frame too: the depth axis stays the largest.
    assert np.argmax(np.diag(res.covariance)[:3]) == 2
    P = np.array([[0.02, -0.03, 0.7], [-0.05, 0.04, 1.2]])
    uv = project_exact(THIN, P).uv
    assert np.abs(triangulate(model, uv[0], uv[1]) - P).max() < 1e-9


def test_perception_refuses_a_built_config_and_names_its_tolerances():
    with pytest.raises(ConfigError, match="mirror2_tilt_rad.*lens_distortion.*nominal"):
        estimate_from_pixels(PSVSConfig.realistic(), np.zeros((6, 2)))


@pytest.fixture(scope="module")
def calibrations():
    """The drawing and the realistic PSVS, each calibrated from 150 projected views of the
    10 x 7 board with 0.05 px corner noise (about 3 s each)."""
    return {name: (truth, bp.calibrate_from_views(bp.projected_views(truth, bp.BUILT_BOARD, bp.BUILT_VIEWS, seed=1), truth.nominal()))
            for name, truth in (("drawing", PSVSConfig()), ("realistic", PSVSConfig.realistic()))}


def _depth_errors(truth, model):
    """Mean depth error (m) of a 5 x 3 grid of points near the axis at 0.5-1.3 m."""
    out = []
    for z in (0.5, 0.7, 0.9, 1.1, 1.3):
        xs, ys = np.meshgrid(np.linspace(-0.05, 0.05, 5) * z, np.linspace(-0.05, 0.05, 3) * z)
        P = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])
        uv = project_exact(truth, P).uv
        out.append(float(np.mean(triangulate(model, uv[0], uv[1])[:, 2] - P[:, 2])))
    return np.array(out)


def test_the_calibrated_general_model_takes_the_tolerances_out(calibrations):
    """Realistic PSVS: the drawing's equations err -3 mm at 0.5 m growing to -20 mm at
    1.3 m (the tolerances' cost grows with depth, as the paper's Fig. 13); the calibrated
    general model errs at most 0.04 mm (two seeds: 0.04 and 0.12 mm; bound 0.3 mm). The
    calibration says so: general model, agreement 1.6 % against the 0.3 % threshold."""
    truth, cal = calibrations["realistic"]
    nominal = _depth_errors(truth, truth.nominal())
    assert nominal[-1] < -0.015 and np.all(np.diff(nominal) < 0)
    assert np.abs(_depth_errors(truth, cal.general)).max() < 3e-4
    assert not cal.ideal and cal.model is cal.general and cal.agreement > 5 * bp.IDEAL_AGREEMENT


def test_the_drawing_calibrates_as_ideal(calibrations):
    """The drawing: the two models agree to 0.1 % (the plate's astigmatism, which the
    general model's per-view pinholes absorb a little better), so the paper's equations
    are chosen, and they reconstruct within 0.5 mm (measured 0.15-0.49 mm at 1.3 m)."""
    truth, cal = calibrations["drawing"]
    assert cal.ideal and cal.model is cal.paper and cal.agreement < bp.IDEAL_AGREEMENT
    assert np.abs(_depth_errors(truth, cal.paper)).max() < 1e-3


def test_calibration_recovers_each_observable_tolerance(calibrations):
    """Each quantity against its truth (projected views, seeds 1 and 2 measured; bounds
    about 3x the worse): the lens (k1 -0.08: err 0.0016; k2 0.1: 0.018; p1, p2: 2.2e-4), the
    relative rotation the mirror tilts make (0.28, 1.20 mrad: err 0.42, 0.81 mrad) and the
    baseline with the plate's offsets (err 0.02 mm along X, 0.09 mm along Z)."""
    truth, cal = calibrations["realistic"]
    rows = {r["quantity"]: r for r in bp.recovery(truth, cal)}
    bounds = {"lens k1": 0.005, "lens k2": 0.06, "lens p1": 7e-4, "lens p2": 7e-4, "left fx": 1.0, "left fy": 1.0,
              "relative rotation x": 1.5, "relative rotation y": 2.5, "relative rotation z": 0.15,
              "relative translation x": 0.06, "relative translation y": 0.07, "relative translation z": 0.3}
    for name, bound in bounds.items():
        assert abs(rows[name]["error"]) < bound, rows[name]
    assert rows["lens k1"]["true"] == -0.08 and rows["relative rotation y"]["true"] == pytest.approx(1.19998, abs=1e-4)
    # The plate's offsets of the right centre: where the drawing's mirrors alone put it,
    # (b + delta, 0, -delta), against the measured centre.
    true_off = np.array([rows[f"relative translation {a}"]["true"] for a in "xyz"]) / 1e3 - (
        truth.right_translation_m - truth.left_translation_m)
    assert np.abs(bp.plate_offsets_m(cal.general) - true_off).max() < 3e-4


def test_the_calibration_file_holds_the_model_and_refuses_another_psvs(tmp_path, calibrations):
    truth, cal = calibrations["realistic"]
    path = save_psvs_calibration(tmp_path / "psvs.json", cal.model, cal.report(), paper=cal.paper)
    doc = json.loads(path.read_text())
    assert doc["schema_version"] == 2 and doc["model"] == "general" and doc["report"]["model"] == "general"
    back = load_psvs_calibration(path, expect=truth)
    assert isinstance(back, CalibratedPSVS) and np.array_equal(back.K_right, cal.general.K_right)
    uv = project_exact(truth, [[0.0, 0.0, 0.9]]).uv
    assert np.array_equal(triangulate(back, uv[0], uv[1]), triangulate(cal.general, uv[0], uv[1]))
    paper_path = save_psvs_calibration(tmp_path / "paper.json", cal.paper, {})
    assert load_psvs_calibration(paper_path) == cal.paper
    with pytest.raises(FileFormatError, match="another PSVS: its width_px is 640, this PSVS's is 800"):
        load_psvs_calibration(path, expect=PSVSConfig(width_px=800, height_px=600, pixel_pitch_m=8e-6))
    with pytest.raises(FileFormatError, match="another PSVS: its baseline_m is 0.1000 m, this PSVS's is 0.1500 m"):
        load_psvs_calibration(path, expect=PSVSConfig(baseline_m=0.15))
    (tmp_path / "bad.json").write_text(json.dumps({**doc, "model": "magic"}))
    with pytest.raises(FileFormatError, match="'model' is 'magic'"):
        load_psvs_calibration(tmp_path / "bad.json")
    (tmp_path / "lack.json").write_text(json.dumps({**doc, "general": {k: v for k, v in doc["general"].items() if k != "K_right_px"}}))
    with pytest.raises(FileFormatError, match="K_right_px"):
        load_psvs_calibration(tmp_path / "lack.json")


def test_pattern_measurements_record_their_model():
    """The accuracy pattern's measurement names the model it reconstructed with (an empty
    image: nothing paired, the model still recorded)."""
    blank = np.zeros((480, 640), np.uint8)
    assert measure_pattern(CalibratedPSVS.from_config(THIN), blank).model == GENERAL_MODEL
    assert measure_pattern(PSVSConfig(), blank).model == PAPER_MODEL
