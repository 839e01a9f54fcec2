"""Rendering cost of the complex image against one plain MuJoCo render.

Same scene (the bench scene with the TOB at 550 mm and the circle pattern behind it),
same resolution (the configuration's, 640 x 480), lean settings (no shadows, no MSAA).
``render_single_ms``: ``mujoco.Renderer.update_scene`` + ``render`` of one view (RGB).
``render_complex_ms``: ``ComplexCamera.render`` (both views, grayscale, eq. 1, noiseless).
The two are timed interleaved, repetition by repetition, so that load on the shared
machine hits both alike; figures are medians.

The servo loop's camera (paradigm 1: the robot world, arm at the paper's initial state,
the TOB at its goal placement; textured floor, table), OpenCV on one thread:
``complex_render_ms``: ``ComplexCamera.render`` with the default sensor effects
(``SensorEffects()``); ``complex_render_views_ms``: its part before the effects (both
views rendered, read back, grayscale); ``complex_render_cpu_ms``: the first per CPU time
of the process (includes the software GL renderer's threads; the load of a shared machine
changes it less). ``complex_render_views_full_ms``: the views of the same camera with
nothing left out (``psvs_sim.sensor.dark_scene`` off: the floor, the table and the sky
drawn as MuJoCo's scene has them, the same pixels), timed interleaved with the others;
``dark_scene_views_speedup``: its ratio to ``complex_render_views_ms``.
"""

from __future__ import annotations

import time

import cv2
import mujoco
import numpy as np

from psvs_sim.geometry import state_to_pose
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.sensor.bench_scene import BenchScene
from psvs_sim.sensor.complex_camera import ComplexCamera, HIDDEN_GROUPS
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sim.servo import paradigm1_setup


def _median_ms(samples) -> float:
    return float(np.median(samples) * 1e3)


def run(quick: bool) -> dict:
    config = PSVSConfig()
    scene = BenchScene(config)
    scene.place("tob", state_to_pose([20, -10, 550, 5, -5, 10]))
    scene.place("pattern", state_to_pose([0, 90, 900, 0, 0, 0]))
    reps = 15 if quick else 150
    option = mujoco.MjvOption()
    for g in HIDDEN_GROUPS:
        option.geomgroup[g] = 0
    timers = {"single": [], "complex": [], "complex_noisy": [], "complex_rgb": []}
    with mujoco.Renderer(scene.model, config.height_px, config.width_px) as single, \
            ComplexCamera(scene.model, config, effects=SensorEffects.noiseless()) as cam, \
            ComplexCamera(scene.model, config, effects=SensorEffects(), rng=0) as noisy, \
            ComplexCamera(scene.model, config, effects=SensorEffects.noiseless(), rgb=True) as rgb:
        def plain():
            single.update_scene(scene.data, "psvs_left", option)
            single.render()

        jobs = {"single": plain, "complex": lambda: cam.render(scene.data),
                "complex_noisy": lambda: noisy.render(scene.data), "complex_rgb": lambda: rgb.render(scene.data)}
        for fn in jobs.values():  # warm up: GL contexts, caches
            fn()
            fn()
        for _ in range(reps):
            for name, fn in jobs.items():
                t = time.perf_counter()
                fn()
                timers[name].append(time.perf_counter() - t)
    single_ms, complex_ms = _median_ms(timers["single"]), _median_ms(timers["complex"])
    ratios = np.array(timers["complex"]) / np.array(timers["single"])
    return {
        "render_width_px": config.width_px,
        "render_height_px": config.height_px,
        "render_repetitions": reps,
        "render_single_ms": single_ms,
        "render_complex_ms": complex_ms,
        "complex_over_single": complex_ms / single_ms,
        "complex_over_single_paired_median": float(np.median(ratios)),
        "render_complex_noisy_ms": _median_ms(timers["complex_noisy"]),
        "render_complex_rgb_ms": _median_ms(timers["complex_rgb"]),
    } | _servo_camera(reps)


def _servo_camera(reps: int) -> dict:
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # "on one core"
    setup = paradigm1_setup("image", noise=True)
    try:
        world = setup.world
        world.set_tob_pose(setup.T_world_tob)
        world.set_joint_state(setup.q0)
        cam = setup.sensor.camera(world)
        culler = cam._culler
        render, views, full, render_cpu = [], [], [], []
        for _ in range(2):  # warm up: GL context, caches
            cam.render(world.data)
        for _ in range(reps):  # interleaved, as above
            t, c = time.perf_counter(), time.process_time()
            cam.render(world.data)
            render.append(time.perf_counter() - t)
            render_cpu.append(time.process_time() - c)
            t = time.perf_counter()
            cam.render_views(world.data)
            views.append(time.perf_counter() - t)
            cam._culler = _LeaveNothingOut()
            t = time.perf_counter()
            cam.render_views(world.data)
            full.append(time.perf_counter() - t)
            cam._culler = culler
    finally:
        setup.close()
        cv2.setNumThreads(threads)
    return {
        "complex_render_ms": _median_ms(render),
        "complex_render_cpu_ms": _median_ms(render_cpu),
        "complex_render_views_ms": _median_ms(views),
        "complex_render_views_full_ms": _median_ms(full),
        "dark_scene_views_speedup": float(np.median(np.array(full) / np.array(views))),
    }


class _LeaveNothingOut:
    """Stands in for a camera's ``DarkSceneCuller``: no geom is ever dark."""

    @staticmethod
    def classify(scn, geoms):
        return None
