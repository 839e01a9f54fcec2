"""The demo's teach-and-replay stages write every file and a report section that links them."""

from pathlib import Path

import pytest


@pytest.mark.slow
def test_run_stages_writes_files_and_report(tmp_path):
    from psvs_sim.pathfile import load_path
    from psvs_sim.teach.story import run_stages

    summaries, md = run_stages(tmp_path, progress=False)
    for f in summaries["files"].values():
        assert Path(f).is_file()
    assert len(load_path(summaries["files"]["teach_path"])) == summaries["teach"]["samples"]
    assert summaries["teach"]["teach_rms_error_mm"] < 1.0
    assert summaries["replay"]["rms_error_mm"] < 0.5 and summaries["replay"]["max_error_mm"] < 2.0
    for link in ("teach/trapezium.png", "replay/fig17.png", "teach/overview.png"):
        assert f"({link})" in md
