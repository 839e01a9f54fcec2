"""Fig. 12 pattern measurements (Section VI-D) and ``psvs-sim accuracy``."""

import csv
import json

import numpy as np
import pytest

from led_synth import pattern_image

from psvs_sim.cli import main
from psvs_sim.geometry import make_pose, rot_z
from psvs_sim.optics import PSVSConfig, project_pinhole
from psvs_sim.perception.detection import Blob, brightness, detect_blobs
from psvs_sim.perception.pattern import PATTERN_DETECTOR, _radius_px, _rows, measure_pattern
from psvs_sim.targets import CirclePattern

CFG = PSVSConfig()
PATTERN = CirclePattern(board_margin_m=0.12)


# Synthetic complex images (tests/perception/led_synth.py): flat discs drawn with their
# pixel coverage at their pinhole centres and radii, so every quantity has an exact truth.
# They come first: fast, so a mutation run (pytest -x) stops on them before the renders.

def _synthetic(pattern, T, **kw):
    img, truth = pattern_image(CFG, T, pattern, **kw)
    return measure_pattern(CFG, img, pattern), truth


def test_synthetic_pattern_each_circle_and_the_disparity_against_the_truth():
    z = 0.6
    m, truth = _synthetic(CirclePattern(), make_pose(rot_z(0.03), [0.01, -0.005, z]))
    assert m.n_blobs == 30 and m.n_pairs == 15 and m.row_count == 5 and m.complete
    # About 3x the measured errors: centres 15 um, diameters 1.0 um, centre distance 1.1 um,
    # depth 1.8 um; the mean disparity u_left - u_right against the circle centres' pinhole
    # images 0.0007 px (a disc's centroid is its centre's image on a plane facing the camera).
    nearest = np.linalg.norm(m.centres_cam[:, None] - truth[None], axis=2).min(axis=0)
    assert nearest.max() < 45e-6
    assert np.abs(m.diameters_m - 0.010).max() < 3e-6
    assert abs(m.center_distance_m - 0.080) < 3.5e-6 and abs(m.depth_m - z) < 6e-6
    uv = project_pinhole(CFG, truth).uv
    assert abs(m.mean_disparity_px - np.mean(uv[0, :, 0] - uv[1, :, 0])) < 0.002


def test_the_middle_row_is_measured_whatever_the_other_rows_lack_and_only_when_whole():
    """Five rows with a circle hidden in rows 1 and 3: the middle row (2) is still whole,
    so the first-to-last distance is measured, and it is that row's (4 spacings)."""
    pattern = CirclePattern(rows=5, cols=5)
    m, _ = _synthetic(pattern, make_pose(np.eye(3), [0.0, 0.0, 0.6]), drop=(6, 18))
    assert m.n_pairs == 23 and m.row_count == 5
    assert abs(m.center_distance_m - 0.080) < 1.5e-6  # measured 0.4 um
    # The middle row itself lacking one: not measured.
    m, _ = _synthetic(pattern, make_pose(np.eye(3), [0.0, 0.0, 0.6]), drop=(12,))
    assert m.n_pairs == 24 and m.row_count == 4 and not m.complete


def test_rows_of_a_rolled_pattern_split_at_half_the_row_pitch():
    """Three columns rolled by asin(0.23) at 0.37 m, the middle circle hidden: in units of
    the row pitch (f s / (Z + B/2), the left virtual camera's depth) the image v steps by
    0.23 within a row, 0.46 across the gap, and 0.513 from one row's last to the next
    row's first; half the pitch splits those last steps only: two rows of three and the
    middle row of two."""
    pattern = CirclePattern(rows=3, cols=3)
    m, _ = _synthetic(pattern, make_pose(rot_z(np.arcsin(0.23)), [0.0, 0.0, 0.37]), drop=(4,))
    assert m.n_pairs == 8 and m.row_count == 2


def test_a_single_circle_in_both_views_is_measured():
    """Two blobs, one circle's two images, are one pair: its depth (measured 14 um off)."""
    pattern = CirclePattern()
    m, truth = _synthetic(pattern, make_pose(np.eye(3), [0.0, 0.0, 0.6]), drop=tuple(range(1, 15)))
    assert m.n_blobs == 2 and m.n_pairs == 1 and not m.complete
    assert abs(m.depth_m - truth[0, 2]) < 45e-6



def test_an_image_without_circles_measures_nothing():
    m = measure_pattern(CFG, np.full((480, 640), 0.03), CirclePattern())
    assert (m.n_blobs, m.n_pairs, m.row_count, m.disparity_mode_px) == (0, 0, 0, None)
    assert m.centres_cam.shape == (0, 3) and m.diameters_m.shape == (0,)
    assert np.isnan([m.depth_m, m.diameter_m, m.center_distance_m]).all() and not m.complete


def test_a_row_longer_than_the_pattern_is_not_its_row():
    """The 3 x 5 pattern described as 3 x 4: its middle row has a circle more than the
    description, so it is not the described row and no distance is measured."""
    img, _ = pattern_image(CFG, make_pose(np.eye(3), [0.0, 0.0, 0.6]), CirclePattern())
    m = measure_pattern(CFG, img, CirclePattern(cols=4))
    assert m.n_pairs == 15 and m.row_count == 5 and np.isnan(m.center_distance_m)


def test_a_pattern_described_with_numpy_integers_is_measured():
    """Rows and columns as read from an array (np.int64) count as Python ints do."""
    pattern = CirclePattern(rows=np.int64(3), cols=np.int64(5))
    m, _ = _synthetic(pattern, make_pose(np.eye(3), [0.0, 0.0, 0.6]))
    assert m.row_count == 5 and abs(m.center_distance_m - 0.080) < 1.5e-6  # measured 0.4 um

def test_the_pattern_detector_keeps_up_to_128_blobs():
    """A 9 x 8 pattern of small circles, 144 blobs: 128 kept (the brightest, see DetectorSettings)."""
    pattern = CirclePattern(rows=8, cols=9, diameter_m=0.004, spacing_m=0.01)
    m, _ = _synthetic(pattern, make_pose(np.eye(3), [0.0, 0.0, 0.6]))
    assert m.n_blobs == 128

def test_rows_split_only_where_v_jumps_by_more_than_the_gap():
    assert _rows(np.array([50.5, 10.0, 30.0, 30.25]), min_gap_px=20.0).tolist() == [1, 0, 0, 0]


def test_diameter_under_uneven_lighting():
    """The board lit 0.1 % a pixel brighter to the right and down (about +-30 % over the
    image): a disc's interior level is the median of a window centred on its centroid, which
    is its mean level, so the median diameter stays right (measured 0.67 um off; a window
    off centre by a few pixels errs by 5-13 um)."""
    m, _ = _synthetic(CirclePattern(), make_pose(np.eye(3), [0.0, 0.0, 0.6]), lighting=(0.001, 0.001))
    assert m.n_pairs == 15 and abs(m.diameter_m - 0.010) < 2e-6



def test_interior_level_is_the_median_of_a_window_centred_on_the_centroid():
    """A flat disc (radius 10 px) under light ramping 5 % a pixel in u and v: over a window
    centred on the centre every column and row pair off about it, so the median is the
    centre's level, the flux that level times the disc's pixels, and the radius
    sqrt(pixels / pi) exactly (float32: 1e-7 px); a window one pixel off errs by 0.1 px."""
    v, u = np.mgrid[:80, :100]
    disc = np.hypot(u - 50, v - 40) <= 10
    img = np.where(disc, 0.5 * (1 + 0.05 * (u - 50) + 0.05 * (v - 40)), 0.0)
    blob = Blob(np.array([50.0, 40.0]), int(disc.sum()), float(img.sum()), float(img.max()), 0.0, 0.05, 0.0, 1.0, (40, 30, 21, 21))
    assert abs(_radius_px(img, 1.0, blob) - np.sqrt(disc.sum() / np.pi)) < 1e-6

@pytest.mark.parametrize("dtype", [np.float64, np.uint8])
def test_radius_of_a_blob_with_a_dark_centre_is_its_area_radius(dtype):
    """A ring (a circle with a hole): its interior is at the background, so no interior
    level exists and the radius falls back to that of a disc of the blob's area (a float
    image's window once left a 1e-9 rounding residue against the float32 background: 6e5 px)."""
    v, u = np.mgrid[:120, :160]
    r = np.hypot(u - 80, v - 60)
    img = np.where((r > 9) & (r < 20), 0.8, 0.03)
    if dtype == np.uint8:
        img = np.round(img * 255).astype(np.uint8)
    gray, full = brightness(img, PATTERN_DETECTOR.channel)
    (blob,) = detect_blobs(img, PATTERN_DETECTOR).blobs
    assert _radius_px(gray, full, blob) == pytest.approx(np.sqrt(blob.area_px / np.pi), rel=1e-12)



@pytest.mark.parametrize("centre", [(80, -8), (-8, 60)])
def test_radius_of_a_disc_cut_by_the_image_edge(centre):
    """A flat disc (radius 15 px) centred 8 px outside the top or the left edge: its window
    is clipped to the image, where the interior level still is, so the radius is that of a
    disc of the visible light, sqrt(lit pixels / pi) (measured 1.5e-7 px off: float32)."""
    v, u = np.mgrid[:120, :160]
    lit = np.hypot(u - centre[0], v - centre[1]) <= 15
    img = np.where(lit, 0.8, 0.03)
    gray, full = brightness(img, PATTERN_DETECTOR.channel)
    (blob,) = detect_blobs(img, PATTERN_DETECTOR).blobs
    assert abs(_radius_px(gray, full, blob) - np.sqrt(lit.sum() / np.pi)) < 5e-7


@pytest.mark.parametrize("area, found", [(20000, 1), (20001, 0)])
def test_the_pattern_detector_takes_blobs_up_to_20000_px(area, found):
    """A 100 x 200 px bright rectangle (a near circle seen close), one pixel more or not."""
    img = np.full((300, 300), 0.03)
    img[50:150, 50:250] = 0.8
    img[150, 100:100 + area - 20000] = 0.8
    assert len(detect_blobs(img, PATTERN_DETECTOR).blobs) == found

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
