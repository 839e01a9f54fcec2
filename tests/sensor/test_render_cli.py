"""psvs-sim render: files, round trip of render.json, and clear errors for bad input."""

import json

import cv2
import numpy as np
import pytest

from psvs_sim.cli import main
from psvs_sim.errors import FileFormatError
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.sensor.experiments import blob_centroids
from psvs_sim.sensor.ground_truth import led_pixels
from psvs_sim.sensor.render_file import read_render


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    cfg = out / "cfg.json"
    assert main(["render", "--out", str(out), "--tob-pose", "20,-10,600,5,-10,15", "--case", "1", "--no-noise",
                 "--save-config", str(cfg)]) == 0
    return out, cfg


def test_render_writes_images_and_a_document_that_round_trips(rendered):
    out, cfg = rendered
    doc = read_render(out / "render.json")
    assert doc["config"] == PSVSConfig(case=1) == PSVSConfig.load(cfg)
    assert doc["tob_pose_cam"]["z_mm"] == pytest.approx(600.0)
    # The LED pixels in the file are the exact projection of the pose in the file ...
    again = led_pixels(doc["config"], doc["T_cam_tob"])
    assert np.allclose(doc["leds_uv"], again.uv, atol=1e-9)
    # ... and where the blobs are in the written views.
    for i, view in enumerate(("left", "right")):
        img = cv2.imread(str(out / f"{view}.png"), cv2.IMREAD_UNCHANGED)
        assert img.shape == (480, 640) and img.dtype == np.uint8
        blobs = blob_centroids(img)
        assert len(blobs) == 3
        for uv in doc["leds_uv"][i]:
            assert np.min(np.linalg.norm(blobs - uv, axis=1)) < 0.5
    complex_img = cv2.imread(str(out / "complex.png"), cv2.IMREAD_UNCHANGED)
    assert 80 < complex_img.max() < 255  # the LEDs' glows, below full scale (half of a view's in eq. 1)
    d = doc["sensor"]["derived"]
    assert d["centres_m"]["left"] == pytest.approx([-0.05, 0.0, -0.05])
    assert doc["sensor"]["config"]["case"] == 1 and doc["sensor"]["config"]["baseline_m"] == 0.1


def test_render_reads_a_config_file_and_rgb(tmp_path, rendered):
    _, cfg = rendered
    assert main(["render", "--out", str(tmp_path), "--config", str(cfg), "--distance", "800", "--rgb", "--seed", "3"]) == 0
    doc = read_render(tmp_path / "render.json")
    assert doc["config"].case == 1 and doc["seed"] == 3
    assert cv2.imread(str(tmp_path / "complex.png")).shape == (480, 640, 3)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--tob-pose", "1,2,3"], "6 comma-separated numbers"),
        (["--tob-pose", "0,0,nan,0,0,0"], "non-finite"),
        (["--tob-pose", "0,0,abc,0,0,0"], "6 comma-separated numbers"),
        (["--distance", "nan"], "finite"),
        (["--distance", "20"], "in front of the PSVS housing"),
    ],
)
def test_bad_pose_input_is_a_clear_error(tmp_path, capsys, argv, message):
    assert main(["render", "--out", str(tmp_path)] + argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "render.json").exists()


def test_unknown_case_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--out", str(tmp_path), "--case", "3"])
    assert exc.value.code == 2 and "invalid choice: 3" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    PSVSConfig().save(bad)
    doc = json.loads(bad.read_text())
    doc["config"]["case"] = 3
    bad.write_text(json.dumps(doc))
    assert main(["render", "--out", str(tmp_path), "--config", str(bad)]) == 2
    assert "case must be 1 or 2" in capsys.readouterr().err


def test_corrupt_render_document_is_named(tmp_path, rendered):
    out, _ = rendered
    doc = json.loads((out / "render.json").read_text())
    del doc["tob_pose_cam"]["z_mm"]
    (tmp_path / "render.json").write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match="z_mm"):
        read_render(tmp_path / "render.json")
