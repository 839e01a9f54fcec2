"""Benchmark of the optics fast path: exact projection (Snell's law through the plate) of
the TOB's three LEDs at 550 mm straight ahead -- the no-render sensor of every training
step -- plus the pinhole projection, reconstruction and a 1000-point batch. Figures are
CPU microseconds per call (median over batches); ``project_leds_wall_us`` is wall-clock."""

from __future__ import annotations

import time

import numpy as np

from psvs_sim.optics import PSVSConfig, project_exact, project_pinhole, reconstruct
from psvs_sim.targets import LedTarget


def _median_us(fn, batches: int, per_batch: int, clock=time.thread_time) -> float:
    """Median over batches of the mean time of one call (microseconds). The default clock
    is the calling thread's CPU time, so that other processes on a shared machine do not
    inflate the figure; ``time.perf_counter`` gives the wall-clock time."""
    fn()  # warm the caches of the configuration
    times = []
    for _ in range(batches):
        t0 = clock()
        for _ in range(per_batch):
            fn()
        times.append((clock() - t0) / per_batch)
    return 1e6 * float(np.median(times))


def run(quick: bool) -> dict:
    config = PSVSConfig()
    leds = LedTarget().led_positions() + np.array([0.0, 0.0, 0.55])  # TOB frame parallel to the camera's
    uv = project_exact(config, leds).uv
    rng = np.random.default_rng(0)
    cloud = np.column_stack([rng.uniform(-0.05, 0.05, 1000), rng.uniform(-0.05, 0.05, 1000), rng.uniform(0.4, 1.3, 1000)])
    batches, per = (15, 100) if quick else (61, 500)
    return {
        "project_leds_us": _median_us(lambda: project_exact(config, leds), batches, per),
        "project_leds_wall_us": _median_us(lambda: project_exact(config, leds), batches, per, time.perf_counter),
        "project_pinhole_leds_us": _median_us(lambda: project_pinhole(config, leds), batches, per),
        "reconstruct_leds_us": _median_us(lambda: reconstruct(config, uv[0], uv[1]), batches, per),
        "project_exact_1000_points_us": _median_us(lambda: project_exact(config, cloud), batches, max(per // 20, 5)),
    }
