"""Perception latency: one 640x480 complex image (rendered by the bench scene with the
default sensor noise) through detection, pairing, reconstruction and pose; wall time
(``perception_ms``) and CPU time (``perception_cpu_ms``), and its two halves: LED
detection alone on the full frame (``perception_detect_ms``) and everything from the
centroids on (``perception_from_pixels_ms``, the fast path's share)."""

from __future__ import annotations

import time

import cv2
import numpy as np

from psvs_sim.geometry import make_pose, rot_x, rot_z, transform_points
from psvs_sim.optics import PSVSConfig, project_pinhole
from psvs_sim.perception.detection import detect_blobs
from psvs_sim.perception.pipeline import LedTracker, estimate_from_pixels
from psvs_sim.sensor.bench_scene import BenchScene
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.targets import LedTarget


def _median_ms(fn, n: int, clock=time.perf_counter) -> float:
    fn()  # warm caches (cached config properties, OpenCV buffers)
    times = []
    for _ in range(n):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return float(np.median(times) * 1e3)


def _complex_image(config, T_cam_tob) -> np.ndarray:
    scene = BenchScene(config)
    scene.place("tob", T_cam_tob)
    with ComplexCamera(scene.model, config, effects=SensorEffects(), rng=0) as cam:
        return cam.render(scene.data).image


def run(quick: bool) -> dict:
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # "on one core"
    try:
        config = PSVSConfig()
        T = make_pose(rot_z(0.3) @ rot_x(0.2), [0.01, -0.01, 0.55])
        image = _complex_image(config, T)
        n = 50 if quick else 1000
        full = LedTracker(config)

        def search():
            full.reset()
            res = full.process(image)
            assert res.found, res.reason

        tracking = LedTracker(config)
        tracking.process(image)
        uv = project_pinhole(config, transform_points(T, LedTarget().led_positions())).uv
        return {
            "perception_ms": _median_ms(search, n),
            # CPU time of this thread (OpenCV runs on it alone): what the load of a shared
            # machine does not change
            "perception_cpu_ms": _median_ms(search, n, time.thread_time),
            "perception_tracking_roi_ms": _median_ms(lambda: tracking.process(image), n),
            "perception_detect_ms": _median_ms(lambda: detect_blobs(image, full.detector), n, time.thread_time),
            "perception_from_pixels_ms": _median_ms(lambda: estimate_from_pixels(config, uv, 0.05), n, time.thread_time),
            "perception_frames": n,
        }
    finally:
        cv2.setNumThreads(threads)
