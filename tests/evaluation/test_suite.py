import copy
import json

import pytest

from psvs_sim.errors import ConfigError, FileFormatError
from psvs_sim.evaluation.suite import AXES, OCCLUSION_START_S, SCHEMA, SCHEMA_VERSION, UNITS, bundled_suites, load_suite
from psvs_sim.scenario import load_scenario

TINY = {"name": "tiny", "description": "two sweeps", "base_scenario": "paradigm1_random",
        "episodes_per_variation": 2, "seed": 5, "max_episode_steps": 60,
        "sweeps": [{"axis": "latency_ms", "values": [0.0, 100.0], "scenario": {}},
                   {"axis": "occlusion_s", "values": [0.0, 0.5], "scenario": {"robot": "puma761"}}]}


def write(path, record):
    path.write_text(json.dumps({"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "units": UNITS,
                                "suite": record}))
    return path


def test_bundled_suites_cover_every_axis_and_the_default_has_1000_episodes():
    assert {"default", "quick"} <= set(bundled_suites())
    default = load_suite("default")
    assert set(default.axes) == set(AXES)
    assert len(default.variations) * default.episodes_per_variation >= 1000
    quick = load_suite("quick")
    assert len(quick.variations) * quick.episodes_per_variation <= 20
    ranges = {a: [v.value for v in default.variations if v.axis == a] for a in default.axes}
    # the ranges: centroid noise 0.01 to 2 px, latency 0 to 200 ms, dropout 0 to 50 %
    assert (ranges["centroid_sigma_px"][0], ranges["centroid_sigma_px"][-1]) == (0.01, 2.0)
    assert (ranges["latency_ms"][0], ranges["latency_ms"][-1]) == (0.0, 200.0)
    assert (ranges["dropout_pct"][0], ranges["dropout_pct"][-1]) == (0.0, 50.0)


def test_the_heldout_suite_measures_the_training_scenarios_on_unseen_seeds():
    heldout = load_suite("heldout")
    assert heldout.seeds() == list(range(1000, 1050))  # psvs-sim train draws its episodes from seed 0 on
    nominal, hard = (v.scenario.to_dict() for v in heldout.variations)
    strip = lambda d: {k: v for k, v in d.items() if k not in ("name", "description")}  # noqa: E731
    assert strip(nominal) == strip(load_scenario("paradigm1_random").to_dict())
    assert strip(hard) == strip(load_scenario("latency100_dropout20").to_dict())


def test_each_variation_is_the_base_scenario_with_its_axis_value(tmp_path):
    suite = load_suite(write(tmp_path / "s.json", TINY))
    base = load_scenario("paradigm1_random")
    assert [v.name for v in suite.variations] == ["latency_ms=0", "latency_ms=100", "occlusion_s=0",
                                                  "occlusion_s=0.5"]
    assert suite.seeds() == [5, 6] and suite.seeds(3) == [5, 6, 7]
    v = suite.variations
    assert v[1].scenario.timing.latency_s == 0.1
    assert v[1].scenario == base.replace(timing={"latency_s": 0.1})
    assert v[2].scenario.disturbances.occlusions == ()
    (occ,) = v[3].scenario.disturbances.occlusions
    assert (occ.led, occ.view, occ.start_s, occ.end_s) == (0, "both", OCCLUSION_START_S, OCCLUSION_START_S + 0.5)
    default = {x.name: x.scenario for x in load_suite("default").variations}
    assert default["baseline_error_mm=0.1"].belief_config().baseline_m - base.true_config().baseline_m == \
        pytest.approx(1e-4, abs=1e-15)
    assert default["dropout_pct=20"].disturbances.frame_dropout_probability == 0.2
    assert default["start_rotation_deg=15"].start.rotation_deg == 15.0
    assert default["target_speed_mm_s=2"].disturbances.target_motion.velocity_mm_s == (2.0, 0.0, 0.0)
    assert default["hand_eye_rotation_error_deg=5"].belief.hand_eye_error_mm_deg == (0, 0, 0, 5.0, 0, 0)


def _broken(change):
    record = copy.deepcopy(TINY)
    change(record)
    return record


@pytest.mark.parametrize("change, message", [
    (lambda r: r.pop("seed"), r"suite is missing the field\(s\) \['seed'\]"),
    (lambda r: r.update(colour="red"), r"suite has unknown field\(s\) \['colour'\]"),
    (lambda r: r.update(episodes_per_variation=2.5), "suite.episodes_per_variation must be an integer"),
    (lambda r: r.update(episodes_per_variation=0), "suite.episodes_per_variation must lie in"),
    (lambda r: r.update(base_scenario="nowhere"), "suite.base_scenario: scenario 'nowhere' is neither"),
    (lambda r: r.update(sweeps=[]), "suite.sweeps must be a non-empty list"),
    (lambda r: r["sweeps"][1].pop("scenario"), r"suite.sweeps\[1\] is missing the field\(s\) \['scenario'\]"),
    (lambda r: r["sweeps"][0].update(axis="wind"), r"suite.sweeps\[0\].axis must be one of"),
    (lambda r: r["sweeps"][0].update(values=[0.0, "fast"]), r"suite.sweeps\[0\].values\[1\] must be a finite number"),
    (lambda r: r["sweeps"][0].update(values=[100.0, 0.0]), r"suite.sweeps\[0\].values must increase strictly"),
    (lambda r: r["sweeps"][0].update(values=[0.0, 5000.0]), r"suite.sweeps\[0\].values\[1\] must be <= 1000"),
    (lambda r: r["sweeps"][1].update(scenario={"robot": "kuka"}), r"suite.sweeps\[1\].scenario: scenario.robot"),
    (lambda r: r["sweeps"][1].update(scenario={"start": {"kind": "goal"}}, axis="start_rotation_deg"),
     r"suite.sweeps\[1\].axis 'start_rotation_deg' sweeps the random start"),
    (lambda r: r["sweeps"].append({"axis": "latency_ms", "values": [100.0], "scenario": {}}),
     r"suite.sweeps\[2\].values\[0\]: the variation 'latency_ms=100' is already in the suite"),
])
def test_a_bad_suite_field_is_an_error_naming_the_file_and_the_field(tmp_path, change, message):
    path = write(tmp_path / "bad.json", _broken(change))
    with pytest.raises(FileFormatError, match=message) as info:
        load_suite(path)
    assert str(path) in str(info.value)


def test_a_suite_of_another_schema_or_no_file_is_refused(tmp_path):
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"schema": "psvs_sim.scenario", "schema_version": 1, "units": {}, "suite": TINY}))
    with pytest.raises(FileFormatError, match="field 'schema' must be 'psvs_sim.suite'"):
        load_suite(other)
    with pytest.raises(ConfigError, match="neither a bundled suite"):
        load_suite(tmp_path / "missing.json")
