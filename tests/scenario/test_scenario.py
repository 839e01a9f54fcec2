"""Scenario files: strict reading, round trips, overrides, bundled scenarios, bad input."""

import json

import numpy as np
import pytest

from psvs_sim.errors import ConfigError, FileFormatError, UnreachableError
from psvs_sim.geometry import invert_pose, rotation_angle, state_to_pose
from psvs_sim.optics import PSVSConfig
from psvs_sim.scenario import Scenario, bundled_names, load_scenario
from psvs_sim.sim.session import build_session

REPO_SCRIPT = "scripts/generate_scenarios.py"


def test_bundled_scenarios_are_what_the_generator_writes():
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    assert subprocess.run([sys.executable, str(root / REPO_SCRIPT), "--check"], cwd=root).returncode == 0


@pytest.mark.parametrize("name", bundled_names())
def test_bundled_round_trip(name, tmp_path):
    s = load_scenario(name)
    assert s.name == name
    path = s.save(tmp_path / "s.json")
    assert Scenario.load(path) == s
    doc = json.loads(path.read_text())
    assert doc["schema"] == "psvs_sim.scenario" and doc["schema_version"] == 2 and "units" in doc


def test_paradigm1_is_the_paper_set_up():
    """The TOB 550 mm along the camera axis, parallel to the camera, with the flange at the paper's final
    state; the camera aimed at the TOB from the paper's initial state (the image centre)."""
    s = load_scenario("paradigm1")
    cfg = s.true_config()
    T_final = state_to_pose((125.000, 1126.500, 121.375, 162.971, 1.293, 0.405))
    T_cam_tob = invert_pose(T_final @ cfg.T_flange_cam) @ s.T_world_tob()
    assert np.allclose(T_cam_tob[:3, 3], [0, 0, 0.55], atol=1e-12) and rotation_angle(T_cam_tob[:3, :3]) < 1e-12
    T_init = state_to_pose((25.125, 1050.125, 299.875, 160.005, 0.003, 9.992))
    p = (invert_pose(T_init @ cfg.T_flange_cam) @ s.T_world_tob())[:3, 3]
    assert np.hypot(p[0], p[1]) / p[2] < 1e-12  # on the optical axis
    assert np.allclose(cfg.T_flange_cam[:3, 3], PSVSConfig().T_flange_cam[:3, 3])  # only tilted


def test_belief_applies_each_error_and_keeps_the_truth():
    s = load_scenario("miscalibrated")
    true, belief = s.true_config(), s.belief_config()
    assert belief.baseline_m - true.baseline_m == pytest.approx(1e-3, abs=1e-15)
    assert belief.focal_length_m / true.focal_length_m == pytest.approx(1.005, abs=1e-15)
    assert np.subtract(belief.principal_point, true.principal_point) == pytest.approx([2.0, -1.0])
    dT = invert_pose(true.T_flange_cam) @ belief.T_flange_cam
    assert np.allclose(dT, state_to_pose([0.5, -0.5, 0.5, 0.2, -0.2, 0.2]), atol=1e-15)
    exact = load_scenario("paradigm1")
    assert exact.belief_config() == exact.true_config()


def test_overrides_merge_and_replace_kinds():
    s = load_scenario("paradigm1", timing={"latency_s": 0.1}, robot="puma560",
                      start={"kind": "joints", "q_rad": [0.0] * 6})
    assert s.timing.latency_s == 0.1 and s.timing.control_dt == 0.028 and s.robot == "puma560"
    assert s.start.kind == "joints" and s.start.q_rad == (0.0,) * 6


def _record():
    return load_scenario("paradigm1").to_dict()


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.pop("timing"), r"missing the field\(s\) \['timing'\]"),
    (lambda d: d["timing"].pop("latency_s"), r"scenario.timing is missing the field\(s\) \['latency_s'\]"),
    (lambda d: d["sensor"].update(colour=True), r"scenario.sensor has unknown field\(s\) \['colour'\]"),
    (lambda d: d.update(robot="kuka"), r"scenario.robot must be one of"),
    (lambda d: d["timing"].update(latency_s="fast"), r"scenario.timing.latency_s must be a finite number"),
    (lambda d: d["timing"].update(control_dt_s=0.029), r"whole multiple"),
    (lambda d: d["sensor"].update(noise=1), r"scenario.sensor.noise must be true or false"),
    (lambda d: d["start"].update(kind="teleport"), r"scenario.start.kind must be one of"),
    (lambda d: d["start"].pop("flange_state_mm_deg"), r"missing the field\(s\) \['flange_state_mm_deg'\]"),
    (lambda d: d["goal"].update(T_cam_tob_mm_deg=[0, 0, 550]), r"scenario.goal.T_cam_tob_mm_deg must be a list of 6"),
    (lambda d: d["disturbances"].update(frame_dropout_probability=1.5), r"frame_dropout_probability must be <= 1"),
    (lambda d: d["disturbances"].update(occlusions=[{"led": 3, "view": "left", "start_s": 0, "end_s": 1}]),
     r"occlusions\[0\].led must lie in \[0, 2\]"),
    (lambda d: d["disturbances"].update(occlusions=[{"led": 0, "view": "left", "start_s": 2, "end_s": 1}]),
     r"end_s \(1.0\) must be after start_s"),
    (lambda d: d["psvs"].pop("baseline_m"), r"scenario.psvs is missing the field\(s\) \['baseline_m'\]"),
    (lambda d: d["target"].update(base_m=-1), r"scenario.target"),
    (lambda d: d["belief"].update(baseline_error_mm=float("nan")), r"baseline_error_mm must be a finite number"),
])
def test_bad_fields_are_named(mutate, message):
    d = _record()
    mutate(d)
    with pytest.raises(ConfigError, match=message):
        Scenario.from_dict(d)


def test_bad_files(tmp_path):
    p = tmp_path / "s.json"
    p.write_text("{not json")
    with pytest.raises(FileFormatError):
        Scenario.load(p)
    d = _record()
    d["timing"].pop("camera_rate_hz")
    p.write_text(json.dumps({"schema": "psvs_sim.scenario", "schema_version": 1, "units": {}, "scenario": d}))
    with pytest.raises(FileFormatError, match="camera_rate_hz"):
        Scenario.load(p)
    with pytest.raises(ConfigError, match="neither a bundled scenario"):
        load_scenario("no_such_scenario")


def test_a_psvs_file_reference_is_read_relative_to_the_scenario(tmp_path):
    PSVSConfig(baseline_m=0.12).save(tmp_path / "psvs.json")
    d = _record()
    d["psvs"] = "psvs.json"
    (tmp_path / "s.json").write_text(json.dumps({"schema": "psvs_sim.scenario", "schema_version": 1, "units": {},
                                                 "scenario": d}))
    assert Scenario.load(tmp_path / "s.json").psvs.baseline_m == 0.12


def test_unreachable_and_unseeable_scenarios_are_refused_before_anything_runs():
    with pytest.raises(UnreachableError, match="scenario.start.flange_state_mm_deg .* out of reach of the puma560"):
        build_session(load_scenario("paradigm1", robot="puma560"))
    with pytest.raises(UnreachableError, match="scenario.goal.flange_state_mm_deg"):
        build_session(load_scenario("paradigm1", goal={"flange_state_mm_deg": [2000, 0, 0, 0, 0, 0]},
                                    start={"kind": "goal"}))
    with pytest.raises(ConfigError, match="cannot see the target at the goal"):
        build_session(load_scenario("paradigm1", goal={"T_cam_tob_mm_deg": [400, 0, 550, 0, 0, 0]}))
    with pytest.raises(ConfigError, match="behind the camera"):
        build_session(load_scenario("paradigm1", goal={"T_cam_tob_mm_deg": [0, 0, -550, 0, 0, 0]}))
    with pytest.raises(ConfigError, match="both views only"):
        build_session(load_scenario("occluded_apex", sensor={"mode": "image"},
                                    disturbances={"occlusions": [{"led": 0, "view": "left", "start_s": 0, "end_s": 1}]}))
    with pytest.raises(ConfigError, match="q_rad .* outside"):
        build_session(load_scenario("paradigm1", start={"kind": "joints", "q_rad": [9.0] * 6}))
