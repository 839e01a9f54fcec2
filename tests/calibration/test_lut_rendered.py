"""The look-up-table calibration end to end on rendered images: the PSVS's two views (default
run) and the prism sensor under R, G, B LEDs (slow), against ground-truth depths."""

import json

import pytest

from psvs_sim.experiments.lut.table import load_tables
from psvs_sim.cli import main


def test_psvs_lut_absorbs_the_plate_and_matches_the_equations(tmp_path):
    from psvs_sim.experiments.lut.psvs import run

    doc = run(tmp_path, depths_mm=(600, 800, 1000, 1200), test_depths_mm=(700, 1100))
    e = doc["depth_errors_between_planes"]
    # the thesis' z-linear interpolation between planes 200 mm apart errs by the curvature of
    # z(d) ~ 1/d: at most (dz)^2 / (4 z) = 14 mm at 700 mm, ~4 mm at 1100 mm
    assert e["lut_bilinear_linear_depth"]["max_abs_mm"] < 0.2**2 / (4 * 0.7) * 1e3 + 3.0
    assert e["lut_bilinear_linear_depth"]["mean_mm"] > 2.0  # the bias has the curvature's sign: z overestimated
    # interpolating 1/z removes it: then the table is as good as the paper's equations
    # (measured 0.74 / 0.48 mm rms: the README's 0.45 / 0.49 mm on a longer run)
    assert e["lut_bilinear_inverse_depth"]["rms_mm"] < 2.0
    assert e["analytic_on_the_lut_matches"]["rms_mm"] < 1.5
    tables, sensor = load_tables(tmp_path / "tables.npz")
    assert sensor == "psvs" and list(tables) == ["gray"]
    assert (tmp_path / "fig4_1.png").stat().st_size > 10_000


def test_cli_bad_input(tmp_path, capsys):
    assert main(["calibrate-lut", "--sensor", "prism", "--out", str(tmp_path), "--width", "10"]) == 2
    assert "--width must lie in" in capsys.readouterr().err


@pytest.mark.slow
def test_prism_lut_per_band_and_averaged(tmp_path):
    from psvs_sim.experiments.prism.board import CircleGridBoard
    from psvs_sim.experiments.lut.prism import run

    board = CircleGridBoard(cols=25, rows=37, spacing_m=0.02, diameter_m=0.015, mark_diameter_m=0.007)
    doc = run(tmp_path, 480, 360, depths_mm=(600, 800, 1000, 1200), test_depths_mm=(700, 1100), board=board, with_edges=False)
    res = doc["depth_errors"]["quadratic_inverse_depth"]
    for band in ("red", "green", "blue", "average"):
        assert res[band]["between_planes"]["n"] > 100
        assert res[band]["between_planes"]["median_abs_mm"] < 40.0
    doc2 = json.loads((tmp_path / "lut.json").read_text())
    assert doc2["schema"] == "psvs_sim.lut_report"
    assert set(load_tables(tmp_path / "tables.npz")[0]) == {"red", "green", "blue"}
