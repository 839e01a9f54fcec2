import math

import pytest

from psvs_sim.errors import FileFormatError
from psvs_sim.evaluation import table


def row(seed=0, **changes):
    r = {"controller": "pbvs:gain=0.5", "variation": "latency_ms=100", "axis": "latency_ms", "sweep_value": 100.0,
         "seed": seed, "success": 1, "end_reason": "success", "steps": 187, "sim_time_s": 5.236,
         "convergence_time_s": 4.956, "final_position_error_mm": 0.71634, "final_orientation_error_deg": 0.054,
         "start_distance_mm": 118.3, "overshoot_mm": 0.0, "path_length_mm": 117.692, "path_ratio": 0.994861,
         "peak_velocity_ratio": 0.042941, "peak_acceleration_ratio": 0.209431, "time_without_tracking_s": 0.0,
         "longest_without_tracking_s": 0.0, "frames_dropped": 3, "detail": ""}
    r.update(changes)
    return r


def test_rows_have_fixed_formats_and_read_back():
    line = table.format_row(row(convergence_time_s=math.nan, detail="controller 'x' raised:\n  ValueError: a, b"))
    assert line == ("pbvs:gain=0.5,latency_ms=100,latency_ms,100,0,1,success,187,5.236,nan,0.7163,0.0540,118.300,"
                    "0.0000,117.692,0.99486,0.04294,0.20943,0.000,0.000,3,"
                    "\"controller 'x' raised: ValueError: a, b\"\n")
    assert table.header().rstrip("\n").split(",") == list(table.COLUMNS)


def test_the_log_appends_whole_lines_and_a_torn_last_line_is_dropped(tmp_path):
    path = tmp_path / "episodes.csv"
    with table.EpisodeLog(path) as log:
        log.append(row(0))
        log.append(row(1, end_reason="controller_nonfinite", success=0))
    rows = table.read_rows(path)
    assert [(r["seed"], r["end_reason"], r["success"]) for r in rows] == [(0, "success", 1), (1, "controller_nonfinite", 0)]
    assert rows[0]["final_position_error_mm"] == 0.7163 and rows[0]["detail"] == ""
    with path.open("a") as fh:
        fh.write(table.format_row(row(2))[:40])  # a machine failure in the middle of a write
    assert [r["seed"] for r in table.read_rows(path)] == [0, 1]


def test_a_file_with_another_header_or_a_bad_value_is_refused(tmp_path):
    path = tmp_path / "episodes.csv"
    path.write_text("controller,seed\npbvs,0\n")
    with pytest.raises(FileFormatError, match="the header must be controller,variation"):
        table.read_rows(path)
    table.write_rows(path, [row(0)])
    path.write_text(path.read_text().replace(",187,", ",many,"))
    with pytest.raises(FileFormatError, match="line 2: column 'steps' holds 'many'"):
        table.read_rows(path)
