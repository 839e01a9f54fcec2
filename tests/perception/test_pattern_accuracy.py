"""Fig. 12 pattern measurements (Section VI-D) and ``psvs-sim accuracy``."""

import csv
import json

import numpy as np
import pytest

from psvs_sim.cli import main
from psvs_sim.geometry import make_pose, rot_z
from psvs_sim.optics import PSVSConfig
from psvs_sim.perception.pattern import measure_pattern
from psvs_sim.targets import CirclePattern

CFG = PSVSConfig()
PATTERN = CirclePattern(board_margin_m=0.12)


@pytest.fixture(scope="module")
def bench():
    from psvs_sim.sensor.bench_scene import BenchScene
    from psvs_sim.sensor.complex_camera import ComplexCamera
    from psvs_sim.sensor.effects import SensorEffects

    scene = BenchScene(CFG, pattern=PATTERN)
    scene.park("tob")
    with ComplexCamera(scene.model, CFG, effects=SensorEffects(), rng=0) as cam:
        yield scene, cam


@pytest.mark.parametrize("z", [0.505, 0.9, 1.255])
def test_pattern_measurements_on_rendered_images(bench, z):
    scene, cam = bench
    scene.place("pattern", make_pose(rot_z(0.02), [0.004, -0.003, z]))
    m = measure_pattern(CFG, cam.render(scene.data).image, PATTERN)
    assert m.n_pairs == PATTERN.rows * PATTERN.cols and m.row_count == PATTERN.cols
    # About 3x the largest error of these three seeded renders (depth 0.0101 / 0.0018 / 0.0193 %,
    # diameter 0.003 / 0.013 / 0.002 mm, centre distance 0.017 / 0.037 / 0.010 mm).
    assert abs(m.depth_m - z) < 0.06e-2 * z
    assert abs(m.diameter_m - PATTERN.diameter_m) < 0.04e-3
    assert abs(m.center_distance_m - (PATTERN.cols - 1) * PATTERN.spacing_m) < 0.11e-3


def test_pattern_not_in_view_gives_nan(bench):
    scene, cam = bench
    scene.park("pattern")
    m = measure_pattern(CFG, cam.render(scene.data).image, PATTERN)
    assert m.n_pairs == 0 and np.isnan(m.depth_m) and not m.complete


def _read(out):
    doc = json.loads((out / "accuracy.json").read_text())
    with open(out / "accuracy.csv") as fh:
        rows = list(csv.DictReader(fh))
    return doc, rows


@pytest.mark.parametrize("rig", ["arm", "bench"])
def test_accuracy_command_noise_free(tmp_path, rig):
    assert main(["accuracy", "--out", str(tmp_path), "--no-noise", "--rig", rig]) == 0
    doc, rows = _read(tmp_path)
    assert doc["schema"] == "psvs_sim.accuracy" and doc["rig"] == rig and doc["noise"] is False
    assert len(rows) == 16 == len(doc["rows"])
    dist = np.array([float(r["distance_mm"]) for r in rows])
    assert np.allclose(dist, 505 + 50 * np.arange(16), atol=1e-6)  # the arm holds the PSVS exactly (IK)
    for key in ("depth_mm", "depth_error_pct", "diameter_mm", "diameter_error_mm", "center_distance_mm", "center_distance_error_mm"):
        assert all(np.isfinite(float(r[key])) for r in rows), key
    # Measured: depth at most 0.052 % (arm) / 0.077 % (bench), centre distance 0.10 / 0.16 mm.
    assert max(abs(float(r["depth_error_pct"])) for r in rows) < 0.1
    assert max(abs(float(r["center_distance_error_mm"])) for r in rows) < 0.5
    assert (tmp_path / "accuracy.png").stat().st_size > 10_000


@pytest.mark.slow
def test_accuracy_with_noise_depth_spread_grows_like_z_squared(tmp_path):
    assert main(["accuracy", "--out", str(tmp_path), "--repeats", "6"]) == 0
    doc, _ = _read(tmp_path)
    law = doc["z2_law"]
    print(json.dumps(law["depth_std_fit"]), law["median_std_to_first_order_ratio"])
    # Z'^2 for a constant disparity noise; the circles also shrink with depth, so their
    # disparity noise grows and the spread grows a little faster.
    assert 1.5 < law["depth_std_fit"]["loglog_slope"] < 3.5
    assert 0.8 < law["median_std_to_first_order_ratio"] < 1.25


def test_accuracy_of_a_built_psvs_refuses_bad_input(tmp_path, capsys):
    built = PSVSConfig.realistic().save(tmp_path / "built.json")
    assert main(["accuracy", "--out", str(tmp_path / "a"), "--config", str(built)]) == 2  # a built PSVS needs --psvs realistic
    assert main(["accuracy", "--out", str(tmp_path / "b"), "--psvs", "realistic", "--calibration-views", "3"]) == 2
    assert main(["accuracy", "--out", str(tmp_path / "c"), "--scenario", "paradigm1_built"]) == 2  # names scenario.psvs
    assert "scenario.psvs describes a built PSVS" in capsys.readouterr().err
    assert not any((tmp_path / d).exists() for d in "abc")


@pytest.mark.slow
def test_accuracy_of_a_built_psvs_nominal_against_calibrated(tmp_path):
    """``--psvs realistic``: the drawing's model errs in depth as the exact projection of the
    built PSVS predicts for a point on the axis (``perception.tolerance.errors``, a second
    method: no rendering, no blobs; measured within 0.4 mm of the pattern's mean from
    -1.7 mm at 505 mm to -16.8 mm at 1255 mm, the Z^2 growth of the paper's Fig. 13), while
    the model its 20-view calibration gives stays within 0.07 % (measured 0.063 %)."""
    from psvs_sim.calibration.files import load_psvs_calibration
    from psvs_sim.perception.tolerance import errors
    from psvs_sim.perception.two_view import GENERAL_MODEL, PAPER_MODEL, CalibratedPSVS

    from psvs_sim.scenario import Scenario

    assert main(["accuracy", "--out", str(tmp_path), "--psvs", "realistic", "--no-noise", "--rig", "bench",
                 "--calibration-views", "20", "--scenario", "paradigm1"]) == 0
    doc, rows = _read(tmp_path)
    truth = PSVSConfig.realistic()
    assert doc["psvs"] == "realistic" and doc["models"] == {"nominal": PAPER_MODEL, "calibrated": GENERAL_MODEL}
    assert PSVSConfig.from_dict(doc["config"]) == truth == Scenario.load(tmp_path / "scenario.json").psvs  # the preset over the scenario's
    assert isinstance(load_psvs_calibration(tmp_path / "calibration.json", expect=truth), CalibratedPSVS)
    assert len(rows) == 32 and {r["model_kind"] for r in rows if r["model"] == "calibrated"} == {GENERAL_MODEL}
    nominal = [r for r in doc["rows"] if r["model"] == "nominal"]
    calibrated = [r for r in doc["rows"] if r["model"] == "calibrated"]
    for r in nominal:
        predicted_mm = errors(truth, r["distance_mm"] / 1000)[0] * 1000
        assert r["mean_depth_error_mm"] == pytest.approx(predicted_mm, abs=0.5), r["distance_mm"]
    assert nominal[-1]["mean_depth_error_mm"] < -15.0
    assert max(abs(r["depth_error_pct"]) for r in calibrated) < 0.07
