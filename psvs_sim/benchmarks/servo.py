"""Servo-v1 throughput and the real-time factor of the rendered paradigm-1 loop.

* ``servo_pose_steps_per_s``: ``psvs_sim/Servo-v1`` in ``"pose"`` mode (fast path: exact
  LED projection + centroid noise + perception from the centroids), PBVS policy actions,
  steps per wall second on one core (median over repetitions of 100 steps).
* ``servo_image_steps_per_s``: the same in ``"image"`` mode (rendered complex images).
* ``servo_realtime_factor``: simulated time / wall time of the paradigm-1 loop on rendered
  images (``psvs-sim servo --mode image`` without the file output).
* ``servo_step_perception_fraction``: share of a pose-mode step spent in perception.
* ``servo_pose_step_outside_sensor_us``: CPU time of a pose-mode step (policy and
  ``env.step``) outside ``sensor.measure`` (the fast sensor and perception): physics, the
  Ruckig limiter, kinematics, control, observation, reward and the Gymnasium wrappers (median
  over repetitions of 100 steps).
* ``servo_pose_physics_fraction``: the pose-mode step rate (zero actions) over the rate of
  the step's ``mj_step`` calls alone (``timing.substeps`` of them, on a copy of the env's
  state), both measured in this run: the share of a step that is physics, the figure that
  carries from one machine to another; ``servo_pose_physics_fraction_pbvs`` the same with
  ``PBVSPolicy`` computing each action.
* ``..._cpu_s`` / ``servo_realtime_factor_cpu``: the same per CPU second of the process
  (``time.process_time``: independent of the load of a shared machine; includes the
  threads of a software GL renderer).
"""

from __future__ import annotations

import time

import cv2
import gymnasium as gym
import mujoco
import numpy as np

import psvs_sim
from psvs_sim.sim.servo import paradigm1_setup, run_servo


def _steps_per_s(env, policy, steps: int, repeats: int) -> tuple[float, float]:
    """Median steps per wall second and per CPU second of the process (the CPU figure does
    not depend on how loaded a shared machine is; it includes a GL renderer's threads)."""
    rates, cpu_rates = [], []
    obs, _ = env.reset(seed=0)
    for _ in range(steps):  # one untimed window: first-use costs (caches, lazy setup) are not the rate
        obs, _, term, trunc, _ = env.step(policy(obs))
        if term or trunc:
            obs, _ = env.reset(seed=0)
    for r in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            obs, _, term, trunc, _ = env.step(policy(obs))
            if term or trunc:
                obs, _ = env.reset(seed=r)
        rates.append(steps / (time.perf_counter() - t0))
        cpu_rates.append(steps / max(time.process_time() - c0, 1e-9))
    return float(np.median(rates)), float(np.median(cpu_rates))


def _physics_steps_per_s(env, steps: int, repeats: int) -> float:
    """Median rate (per wall second) of a step's ``mj_step`` calls alone, on a copy of the env's
    state with the actuators holding their last command."""
    base = env.unwrapped
    model, substeps = base.session.world.model, base.session.loop.timing.substeps
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, base.session.world.data)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps * substeps):
            mujoco.mj_step(model, data)
        rates.append(steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def _sensor_share(env, policy, steps: int, repeats: int) -> tuple[float, float]:
    """Share of the wall time spent in ``sensor.measure``, and the median CPU time (us) per
    step outside it (policy included)."""
    base = env.unwrapped
    sensor = base.session.sensor
    wall, cpu = [0.0], [0.0]
    inner = sensor.measure

    def timed(world):
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            return inner(world)
        finally:
            wall[0] += time.perf_counter() - t0
            cpu[0] += time.process_time() - c0

    sensor.measure = timed
    fractions, outside_us = [], []
    try:
        obs, _ = env.reset(seed=0)
        for r in range(repeats):
            wall[0] = cpu[0] = 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(steps):
                obs, _, term, trunc, _ = env.step(policy(obs))
                if term or trunc:
                    obs, _ = env.reset(seed=r + 1)
            fractions.append(wall[0] / (time.perf_counter() - t0))
            outside_us.append((time.process_time() - c0 - cpu[0]) / steps * 1e6)
    finally:
        sensor.measure = inner
    return float(np.median(fractions)), float(np.median(outside_us))


def run(quick: bool) -> dict:
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # "on one core"
    try:
        env = gym.make("psvs_sim/Servo-v1")
        policy = psvs_sim.PBVSPolicy.for_env(env)
        n = 3 if quick else 10
        pose, pose_cpu = _steps_per_s(env, policy, 100, n)
        zero = np.zeros(6, dtype=np.float32)
        idle, _ = _steps_per_s(env, lambda _obs: zero, 100, n)
        physics = _physics_steps_per_s(env, 100, n)
        fraction, outside_us = _sensor_share(env, policy, 100, n)
        env.close()
        env = gym.make("psvs_sim/Servo-v1", obs_mode="image")
        base = env.unwrapped
        # image observations: the same PBVS actions, from the env's own pose estimate
        pose_of = lambda _obs: policy(np.concatenate([base._last_e, [float(base._tracked)]]))  # noqa: E731
        image, image_cpu = _steps_per_s(env, pose_of, 20 if quick else 100, 3 if quick else 5)
        env.close()
        setup = paradigm1_setup("image", noise=True)
        c0 = time.process_time()
        run_ = run_servo(setup, duration_s=1.0 if quick else 4.0, tol_mm=1e-9, tol_deg=1e-9, progress=False,
                         images=False)
        rt_cpu = run_.summary["sim_time_s"] / max(time.process_time() - c0, 1e-9)
        setup.close()
    finally:
        cv2.setNumThreads(threads)
    return {
        "servo_pose_steps_per_s": pose,
        "servo_pose_steps_per_cpu_s": pose_cpu,
        "servo_pose_physics_steps_per_s": physics,
        "servo_pose_physics_fraction": idle / physics,
        "servo_pose_physics_fraction_pbvs": pose / physics,
        "servo_image_steps_per_s": image,
        "servo_image_steps_per_cpu_s": image_cpu,
        "servo_realtime_factor": run_.summary["realtime_factor"],
        "servo_realtime_factor_cpu": rt_cpu,
        "servo_step_perception_fraction": fraction,
        "servo_pose_step_outside_sensor_us": outside_us,
    }
