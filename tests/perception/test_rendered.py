"""Perception on complex images rendered by MuJoCo (the RENDER engineer's bench scene and
ComplexCamera with the default sensor noise). Only tests touch MuJoCo; the perception
package itself never imports it."""

import numpy as np
import pytest
from led_scenes import random_pose

from psvs_sim.geometry import rotation_angle, transform_points
from psvs_sim.optics import PSVSConfig
from psvs_sim.perception.pipeline import LedTracker, estimate_from_pixels
from psvs_sim.targets import LedTarget


def _run(n, seed, case=2):
    from psvs_sim.sensor.bench_scene import BenchScene
    from psvs_sim.sensor.complex_camera import ComplexCamera
    from psvs_sim.sensor.effects import SensorEffects
    from psvs_sim.sensor.plate_pinhole import project
    from psvs_sim.sensor.psvs_rig import view_pinhole

    cfg = PSVSConfig(case=case)
    drawn = [view_pinhole(cfg, view) for view in ("left", "right")]
    scene = BenchScene(cfg)
    rng = np.random.default_rng(seed)
    tracker = LedTracker(cfg)
    rows = []
    with ComplexCamera(scene.model, cfg, effects=SensorEffects(), rng=seed) as cam:
        for _ in range(n):
            T, _ = random_pose(rng, cfg)
            scene.place("tob", T)
            tracker.reset()
            res = tracker.process(cam.render(scene.data).image)
            assert res.status == "found", res.reason
            # The renderer draws a pinhole camera per view (the right one fitted to the
            # refraction of the splitter plate, see psvs_rig.view_pinhole): its projection
            # of the LEDs is the truth for the detector, and the pose perception finds from
            # those exact pixels the truth for the rest of the pipeline. The difference of
            # that pose from T is the sensor's model error (the paper's single-centre model
            # of the plate), not perception's: it is reported, not held to the noise bound.
            leds = transform_points(T, LedTarget().led_positions())
            pin = np.array([project(K, T_cam_view[:3, 3], leds) for K, T_cam_view in drawn])
            assert np.abs(res.uv_left - pin[0]).max() < 0.25 and np.abs(res.uv_right - pin[1]).max() < 0.25
            T_ref = estimate_from_pixels(cfg, pin, 0.01).T_cam_tob
            sig = res.pose_sigma
            rows.append((np.linalg.norm(res.T_cam_tob[:3, 3] - T_ref[:3, 3]),
                         rotation_angle(res.T_cam_tob[:3, :3] @ T_ref[:3, :3].T),
                         np.linalg.norm(sig[:3]), np.linalg.norm(sig[3:]),
                         np.linalg.norm(T_ref[:3, 3] - T[:3, 3]), rotation_angle(T_ref[:3, :3] @ T[:3, :3].T)))
    return np.median(np.array(rows), axis=0)


def test_rendered_images_smoke():
    med = _run(8, seed=1)
    assert med[0] < 2 * med[2] and med[1] < 2 * med[3]


@pytest.mark.slow
@pytest.mark.parametrize("case", [2, 1])
def test_500_rendered_random_poses_with_default_noise(case):
    med = _run(500, seed=20 + case, case=case)
    print(f"rendered, case {case}: median origin error {med[0] * 1e3:.4f} mm (first-order rms {med[2] * 1e3:.4f}), "
          f"orientation {np.degrees(med[1]):.4f} deg (first-order rms {np.degrees(med[3]):.4f}); sensor model error "
          f"{med[4] * 1e3:.4f} mm, {np.degrees(med[5]):.4f} deg")
    assert med[0] < 2 * med[2] and med[1] < 2 * med[3]
