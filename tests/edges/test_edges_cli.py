"""``psvs-sim edges``: files written, summary readable, parameter errors clear."""

import csv

import pytest

from psvs_sim.cli import main
from psvs_sim.experiments.edges.report import SCHEMA, SCHEMA_VERSION
from psvs_sim.fileio import read_json_document


def test_pliers_run_writes_images_csv_and_summary(tmp_path, capsys):
    assert main(["edges", "--scene", "pliers", "--out", str(tmp_path), "--points", "5", "--pairs", "100"]) == 0
    for name in ("complex.png", "edges.png", "selected.png", "correspondence.png", "disparity_map.png"):
        assert (tmp_path / name).stat().st_size > 1000
    doc = read_json_document(tmp_path / "summary.json", SCHEMA, [SCHEMA_VERSION])
    assert doc["status_counts"] == {"matched": 1} and doc["pairs_total"] == 100
    # The mean distance to the pliers' outline against the first-order pixel-quantisation bound
    # (edges.accuracy): measured 1.00 with 100 pairs (1.08 with 500, README). A distance to an
    # outline cannot exceed the 3-D error, so well beyond 1 is a reconstruction error; far
    # below 1 the error measure would be broken.
    assert 0.5 < doc["accuracy"]["error_over_bound"] < 1.5
    rows = list(csv.DictReader(open(tmp_path / "pairs.csv")))
    assert len(rows) == 100 and {"u_left_px", "disparity_px", "z_mm", "error_mm", "bound_mm"} <= set(rows[0])
    assert 700 < float(rows[0]["z_mm"]) < 800  # the pliers lie at 750 mm
    assert "mean 3-D error" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, match",
    [(["--points", "1"], "selected_points must lie in \\[2, 100\\]"), (["--pairs", "1001"], "pairs must lie in \\[3, 1000\\]"),
     (["--deviation", "-1"], "row_deviation_px must be an integer >= 0")],
)
def test_parameters_outside_the_papers_ranges_exit_2_with_a_message(tmp_path, capsys, args, match):
    assert main(["edges", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert "error" in err and __import__("re").search(match, err)
    assert not (tmp_path / "summary.json").exists()


def test_a_complex_image_file_runs_without_ground_truth_and_bad_files_are_named(tmp_path, capsys):
    import cv2
    import numpy as np

    rendered = tmp_path / "rendered"
    assert main(["edges", "--scene", "pliers", "--out", str(rendered), "--pairs", "20"]) == 0
    out = tmp_path / "from_file"
    assert main(["edges", "--image", str(rendered / "complex.png"), "--out", str(out), "--pairs", "20"]) == 0
    doc = read_json_document(out / "summary.json", SCHEMA, [SCHEMA_VERSION])
    assert doc["source"] == "image" and doc["accuracy"] is None and doc["pairs_total"] == 20
    first = read_json_document(rendered / "summary.json", SCHEMA, [SCHEMA_VERSION])
    assert doc["edges"][0]["distance_px"] == first["edges"][0]["distance_px"]
    capsys.readouterr()
    assert main(["edges", "--image", str(tmp_path / "missing.png"), "--out", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err
    cv2.imwrite(str(tmp_path / "small.png"), np.zeros((100, 200), np.uint8))
    assert main(["edges", "--image", str(tmp_path / "small.png"), "--out", str(out)]) == 2
    assert "image is 200x100 px but the PSVS configuration is 640x480 px" in capsys.readouterr().err
