"""``psvs-sim info --json``, ``psvs-sim demo`` and ``psvs-sim compile`` run as the installed command."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from psvs_sim import jit
from psvs_sim.cli import main
from psvs_sim.fileio import read_json_document

EXE = shutil.which("psvs-sim", path=str(Path(sys.executable).parent)) or shutil.which("psvs-sim")
ENV = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _run(*args, cwd=None):
    assert EXE, "psvs-sim is not installed next to this Python"
    return subprocess.run([EXE, *args], capture_output=True, text=True, env=ENV, cwd=cwd, timeout=300)


def test_info_json():
    proc = _run("info", "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert {"robot", "dof", "reach_m", "joint_limits_deg", "robot_mjcf", "scene_mjcf", "versions"} <= set(info)
    assert info["robot"] == "puma761" and info["dof"] == 6
    # reach: a2 + d4 + flange stretched out, with the 0.19 m shoulder offset
    assert info["reach_m"] == pytest.approx(np.hypot(0.650 + 0.600 + 0.078, 0.190), abs=1e-6)
    assert info["joint_limits_deg"]["lower"][1] == pytest.approx(-45.0)
    assert Path(info["robot_mjcf"]).is_file() and Path(info["scene_mjcf"]).is_file()
    assert info["versions"]["mujoco"] and info["versions"]["pin"]


def test_info_text_and_bad_robot():
    proc = _run("info", "--robot", "puma560")
    assert proc.returncode == 0 and "puma560" in proc.stdout and "joint6" in proc.stdout
    proc = _run("info", "--robot", "puma999")
    assert proc.returncode == 2 and "--robot must be one of" in proc.stderr


def test_demo_writes_image_and_summary(tmp_path):
    out = tmp_path / "demo"
    proc = _run("demo", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    summary = read_json_document(out / "summary.json", "psvs_sim.demo_summary", (1,))
    np.testing.assert_allclose(summary["achieved_state"], summary["target_state"], atol=1e-3)
    assert summary["target_state"] == [25.125, 1050.125, 299.875, 160.005, 0.003, 9.992]
    assert summary["ik"]["success"] and summary["ik"]["position_error_m"] < 1e-6
    assert summary["tracking"]["max_error_rad"] < 1e-3
    image = cv2.imread(str(out / "overview.png"))
    assert image.shape == (480, 640, 3) and image.std() > 10


def test_compile_leaves_the_kernels_of_the_main_paths_in_the_cache(capsys):
    assert main(["compile", "--no-image", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["cache_dir"] == str(jit.cache_dir()) and report["skipped"] == []
    assert report["compiled"] + report["loaded_from_cache"] >= 10
    # a new process finds every kernel of those paths in the cache
    done = _run("compile", "--no-image", "--json")
    again = json.loads(done.stdout)
    assert done.returncode == 0 and again["compiled"] == 0 and again["loaded_from_cache"] >= 10
