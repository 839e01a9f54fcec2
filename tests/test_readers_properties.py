"""Property-based tests of every file reader and of the command-line parsers (issue 18):
any byte string, any JSON value, any valid document with fields replaced by any JSON value
or removed, gives either a valid object or the project's own error (``PsvsSimError``) with
a message; never another exception. The command line: any arguments give a namespace or
argparse's exit 2, and the value parsers a value or an ``InvalidInputError``.

Examples per property: EXAMPLES (100) each, the same ones every run (derandomized), deadline
off; about 45 s for all of them.
"""

import copy
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from psvs_sim.errors import PsvsSimError

EXAMPLES = int(os.environ.get("PSVS_PROPERTY_EXAMPLES", "100"))
# Derandomized: the default suite tries the same examples every run (green stays green);
# PSVS_PROPERTY_EXAMPLES=2000 PSVS_PROPERTY_RANDOM=1 explores new ones.
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=not os.environ.get("PSVS_PROPERTY_RANDOM"),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
WORK = Path(tempfile.mkdtemp(prefix="psvs-readers-"))

SCALARS = (st.none() | st.booleans() | st.integers() | st.floats()
           | st.integers(min_value=10**308, max_value=10**400).map(lambda i: i * (-1) ** (i % 2))  # JSON ints beyond floats
           | st.text(max_size=12) | st.sampled_from(["", "mm", "m", "deg", "NaN", "1e309", "-0"]))
JSON = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner, max_size=6),
                    max_leaves=24)


@st.composite
def mutated(draw, doc, most: int = 3):
    """``doc`` with 1..most of its fields (at any depth) replaced by any JSON value or removed."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, most))):
        parent, key, node = None, None, doc
        while isinstance(node, (dict, list)) and len(node) > 0:
            keys = list(node) if isinstance(node, dict) else list(range(len(node)))
            parent, key = node, draw(st.sampled_from(keys))
            node = node[key]
            if draw(st.integers(0, 3)) == 0:  # mostly deeper: the leaves are where the numbers are
                break
        if parent is None:
            return draw(JSON)
        if isinstance(parent, dict) and draw(st.integers(0, 3)) == 0:
            del parent[key]
        else:
            parent[key] = draw(SCALARS | JSON)
    return doc


def _bytes_of(valid: bytes):
    """Any bytes, and the valid file truncated, with a byte changed, or with bytes appended."""
    edits = st.tuples(st.integers(0, max(len(valid) - 1, 0)), st.integers(0, 255)).map(
        lambda e: valid[: e[0]] + bytes([e[1]]) + valid[e[0] + 1:])
    return (st.binary(max_size=600) | st.integers(0, len(valid)).map(lambda n: valid[:n]) | edits
            | st.binary(min_size=1, max_size=20).map(lambda b: valid + b))


def _read(reader, data: bytes, name: str):
    """``reader`` on a file holding ``data``: its result, or None for a PsvsSimError (which must say something)."""
    path = WORK / name
    path.write_bytes(data)
    try:
        return reader(path)
    except PsvsSimError as exc:
        assert str(exc).strip(), f"{type(exc).__name__} without a message"
        return None


def _json_bytes(doc) -> bytes:
    return json.dumps(doc).encode()  # NaN and Infinity as Python writes them: json.loads reads them back


# -- the readers and a valid file of each ------------------------------------------------------


def _valid_path_file() -> Path:
    from psvs_sim.pathfile import TaughtPath, save_path

    t = np.arange(6) * 0.07
    states = np.column_stack([t * 100, t * 50, 300 + t, 170 + t, 2 * t, t])
    return save_path(WORK / "valid_path.json", TaughtPath(t, states, 0.07, {"seed": 0}, truth_states=states + 0.01))


def _valid_psvs_config() -> Path:
    from psvs_sim.optics.config import PSVSConfig

    return PSVSConfig().save(WORK / "valid_psvs.json")


def _valid_psvs_calibration() -> Path:
    from psvs_sim.calibration.files import save_psvs_calibration
    from psvs_sim.optics.config import PSVSConfig

    return save_psvs_calibration(WORK / "valid_psvs_cal.json", PSVSConfig(), {"views": 12})


def _valid_rig_calibration() -> Path:
    from psvs_sim.experiments.stereo.calibrate import save_rig_calibration
    from psvs_sim.experiments.stereo.rig import StereoRigConfig

    return save_rig_calibration(WORK / "valid_rig_cal.json", StereoRigConfig.ideal(), {"views": 12})


def _valid_render() -> Path:
    from psvs_sim.fileio import write_json_document
    from psvs_sim.optics.config import PSVSConfig
    from psvs_sim.sensor import render_file

    payload = {"tob_pose_cam": dict(zip(render_file.POSE_KEYS, [10.0, -5.0, 600.0, 1.0, 2.0, 3.0])),
               "leds_px": {"left": [[500.0, 240.0], [400.0, 300.0], None and [0, 0] or [400.0, 180.0]],
                           "right": [[250.0, 240.0], [150.0, 300.0], [None, None]]},
               "sensor": {"config": PSVSConfig().to_dict()}}
    return write_json_document(WORK / "valid_render.json", render_file.SCHEMA, render_file.SCHEMA_VERSION,
                               render_file.UNITS, payload)


def _valid_limits() -> Path:
    from psvs_sim.robot import model_path

    return Path(model_path("puma761")).parent / "limits.json"


def _valid_scenario() -> Path:
    from psvs_sim.scenario import load_scenario

    return load_scenario("puma560_b120_latency100_dropout10").save(WORK / "valid_scenario.json")


def _valid_suite() -> Path:
    from importlib import resources

    path = WORK / "valid_suite.json"
    path.write_bytes((resources.files("psvs_sim.evaluation") / "suites" / "quick.json").read_bytes())
    return path


def _valid_tables() -> Path:
    from psvs_sim.experiments.lut.table import BandTable, save_tables

    K, M = 3, 4
    uv = np.arange(K * M, dtype=float).reshape(K, M)
    table = BandTable("red", np.array([0.4, 0.5, 0.6]), np.array([[0, 0], [0, 1], [1, 0], [1, 1]]),
                      uv + 100, uv + 50, uv + 10, uv + 50, image_size=(640, 480))
    save_tables(WORK / "valid_tables.npz", {"red": table}, "psvs")
    return WORK / "valid_tables.npz"


def _valid_image() -> Path:
    from psvs_sim.fileio import atomic_write_png

    return atomic_write_png(WORK / "valid.png", (np.arange(64 * 48) % 251).astype(np.uint8).reshape(48, 64))


def _load_path(p):
    from psvs_sim.pathfile import TaughtPath, load_path

    out = load_path(p)
    assert isinstance(out, TaughtPath) and len(out) >= 2 and np.all(np.isfinite(out.states))
    return out


def _psvs_load(p):
    from psvs_sim.optics.config import PSVSConfig

    assert isinstance(PSVSConfig.load(p), PSVSConfig)


def _psvs_cal(p):
    from psvs_sim.calibration.files import load_psvs_calibration
    from psvs_sim.optics.config import PSVSConfig

    assert isinstance(load_psvs_calibration(p), PSVSConfig)


def _rig_cal(p):
    from psvs_sim.experiments.stereo.calibrate import load_rig_calibration
    from psvs_sim.experiments.stereo.rig import StereoRigConfig

    assert isinstance(load_rig_calibration(p), StereoRigConfig)


def _render(p):
    from psvs_sim.sensor.render_file import read_render

    doc = read_render(p)
    assert doc["leds_uv"].shape == (2, 3, 2) and doc["T_cam_tob"].shape == (4, 4)


def _limits(p):
    from psvs_sim.robot.model import read_limits_file

    lim = read_limits_file(p)
    assert np.all(lim.lower < lim.upper)


def _scenario(p):
    from psvs_sim.scenario import Scenario

    assert isinstance(Scenario.load(p), Scenario)


def _suite(p):
    from psvs_sim.evaluation.suite import Suite, load_suite

    assert isinstance(load_suite(p), Suite)


def _tables(p):
    from psvs_sim.experiments.lut.table import load_tables

    tables, sensor = load_tables(p)
    assert isinstance(sensor, str) and all(t.z_m.ndim == 1 for t in tables.values())


def _image(p):
    from psvs_sim.cli.locate import read_image

    assert isinstance(read_image(p), np.ndarray)


def _points(p):
    from psvs_sim.teach.shapes import UserShape, load_points_csv

    assert isinstance(load_points_csv(p), UserShape)


JSON_READERS = {  # name: (reader, valid file)
    "taught path (pathfile.load_path)": (_load_path, _valid_path_file),
    "PSVS config (optics.config.PSVSConfig.load)": (_psvs_load, _valid_psvs_config),
    "PSVS calibration (calibration.files.load_psvs_calibration)": (_psvs_cal, _valid_psvs_calibration),
    "rig calibration (experiments.stereo.calibrate.load_rig_calibration)": (_rig_cal, _valid_rig_calibration),
    "render document (sensor.render_file.read_render)": (_render, _valid_render),
    "joint limits (robot.model.read_limits_file)": (_limits, _valid_limits),
    "scenario (scenario.Scenario.load)": (_scenario, _valid_scenario),
    "evaluation suite (evaluation.suite.load_suite)": (_suite, _valid_suite),
}
BINARY_READERS = {
    **JSON_READERS,
    "LUT tables NPZ (calibration.lut.load_tables)": (_tables, _valid_tables),
    "complex image (cli.locate.read_image)": (_image, _valid_image),
}


@pytest.mark.parametrize("name", list(JSON_READERS))
def test_valid_files_read(name):
    reader, valid = JSON_READERS[name]
    path = valid()
    reader(path)  # the starting point of the mutations is itself valid


@pytest.mark.parametrize("name", list(BINARY_READERS))
def test_any_bytes_give_an_object_or_a_clear_error(name):
    reader, valid = BINARY_READERS[name]
    data = valid().read_bytes()

    @SETTINGS
    @given(_bytes_of(data))
    def check(blob):
        _read(reader, blob, "bytes.bin" if "NPZ" in name or "image" in name else "bytes.json")

    check()


@pytest.mark.parametrize("name", list(JSON_READERS))
def test_any_json_document_gives_an_object_or_a_clear_error(name):
    reader, valid = JSON_READERS[name]
    doc = json.loads(valid().read_text())

    @SETTINGS
    @given(mutated(doc) | JSON)
    def check(value):
        _read(reader, _json_bytes(value), "doc.json")

    check()


@SETTINGS
@given(mutated(json.loads(json.dumps(__import__("psvs_sim.optics.config", fromlist=["PSVSConfig"]).PSVSConfig().to_dict()))) | JSON)
def test_psvs_config_from_dict(value):
    from psvs_sim.optics.config import PSVSConfig

    try:
        assert isinstance(PSVSConfig.from_dict(value), PSVSConfig)
    except PsvsSimError as exc:
        assert str(exc)


@SETTINGS
@given(st.text(alphabet=st.sampled_from(list("xyz_m,0123456789.-e \n\tnaif")), max_size=80)
       | st.text(max_size=60).map(lambda s: "x_mm,y_mm,z_mm\n" + s))
def test_points_csv(text):
    _read(_points, text.encode("utf-8", "surrogatepass"), "points.csv")


# -- the command line ----------------------------------------------------------------------------

def _options():
    from psvs_sim.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")  # argparse keeps its subparsers here
    return {name: sorted(s for a in p._actions for s in a.option_strings if s not in ("-h", "--help"))
            for name, p in sub.choices.items()}


OPTIONS = _options()
VALUES = (st.sampled_from(["0", "-1", "1e309", "nan", "-25,10,720,-6,5,-12", "1,2", "", "x", "--", "-", "1,,2", "--out"])
          | st.text(max_size=10) | st.integers().map(str) | st.floats().map(str))


@st.composite
def command_lines(draw):
    name = draw(st.sampled_from(sorted(OPTIONS)))
    argv = [name]
    for _ in range(draw(st.integers(0, 6))):
        if OPTIONS[name] and draw(st.booleans()):
            argv.append(draw(st.sampled_from(OPTIONS[name])))
        argv.append(draw(VALUES))
    return argv


@SETTINGS
@given(command_lines())
def test_any_command_line_parses_or_exits_2(argv):
    from psvs_sim.cli import parse_args

    try:
        args = parse_args(argv)
    except SystemExit as exc:  # argparse's usage line and error
        assert exc.code == 2
        return
    assert args.command == argv[0]


@SETTINGS
@given(VALUES | st.lists(VALUES, min_size=6, max_size=6).map(",".join))
def test_pose_and_gain_values(text):
    from psvs_sim.cli.render import parse_pose
    from psvs_sim.cli.servo import parse_gain
    from psvs_sim.errors import InvalidInputError

    for parse in (parse_pose, parse_gain):
        try:
            parse(text)
        except InvalidInputError as exc:
            assert str(exc)
