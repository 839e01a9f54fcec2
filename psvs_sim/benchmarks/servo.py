"""Servo-v1 throughput and the real-time factor of the rendered paradigm-1 loop.

* ``servo_pose_steps_per_s``: ``psvs_sim/Servo-v1`` in ``"pose"`` mode (fast path: exact
  LED projection + centroid noise + perception from the centroids), PBVS policy actions,
  steps per wall second on one core (median over blocks of 100 steps).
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
  state): the share of a step that is physics, the figure that carries from one machine to
  another; ``servo_pose_physics_fraction_pbvs`` the same with ``PBVSPolicy`` computing each
  action. The three rates are measured interleaved, a block of each per round, and each
  fraction is the median of the rounds' ratios (the phases of a shared machine weigh on
  both sides alike); ``servo_pose_physics_steps_per_s`` is the physics rate's median.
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


class _Stepper:
    """An env stepped in timed blocks of ``steps`` steps, resetting (to seeds 1, 2, ...) where
    an episode ends; the first block is untimed (first-use costs: caches, lazy setup)."""

    def __init__(self, env, policy, steps: int):
        self.env, self.steps, self.resets = env, steps, 0
        self.obs, _ = env.reset(seed=0)
        self.block(policy)

    def block(self, policy) -> tuple[float, float]:
        """Steps per wall second and per CPU second of the process (the CPU figure does not
        depend on how loaded a shared machine is; it includes a GL renderer's threads) of a
        block with ``policy`` computing the actions."""
        env = self.env
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(self.steps):
            self.obs, _, term, trunc, _ = env.step(policy(self.obs))
            if term or trunc:
                self.resets += 1
                self.obs, _ = env.reset(seed=self.resets)
        return self.steps / (time.perf_counter() - t0), self.steps / max(time.process_time() - c0, 1e-9)


def _steps_per_s(env, policy, steps: int, repeats: int) -> tuple[float, float]:
    """Median steps per wall second and per CPU second over ``repeats`` blocks (_Stepper)."""
    stepper = _Stepper(env, policy, steps)
    rates = np.array([stepper.block(policy) for _ in range(repeats)])
    return float(np.median(rates[:, 0])), float(np.median(rates[:, 1]))


def _physics_block(env, steps: int) -> float:
    """Rate (per wall second) of ``steps`` steps' ``mj_step`` calls alone, on a copy of the
    env's state with the actuators holding their last command."""
    base = env.unwrapped
    model, substeps = base.session.world.model, base.session.loop.timing.substeps
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, base.session.world.data)
    t0 = time.perf_counter()
    for _ in range(steps * substeps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - t0)


def _pose_rates(env, policy, steps: int, rounds: int) -> dict:
    """The pose-mode step rates with ``policy`` and with zero actions and the physics rate,
    measured interleaved (a block of each per round, so that the phases of a shared machine
    weigh on all three alike): their medians, and the fractions as medians of the rounds'
    ratios."""
    zero = np.zeros(6, dtype=np.float32)
    idle = lambda _obs: zero  # noqa: E731
    stepper, rows = _Stepper(env, policy, steps), []
    for _ in range(rounds):
        (pose, pose_cpu), (idle_rate, _) = stepper.block(policy), stepper.block(idle)
        physics = _physics_block(env, steps)
        rows.append((pose, pose_cpu, physics, idle_rate / physics, pose / physics))
    med = np.median(np.array(rows), axis=0)
    return {
        "servo_pose_steps_per_s": float(med[0]),
        "servo_pose_steps_per_cpu_s": float(med[1]),
        "servo_pose_physics_steps_per_s": float(med[2]),
        "servo_pose_physics_fraction": float(med[3]),
        "servo_pose_physics_fraction_pbvs": float(med[4]),
    }


def _sensor_share(env, policy, steps: int, repeats: int) -> tuple[float, float]:
    """Share of the wall time spent in ``sensor.measure``, and the median CPU time (us) per
    step outside it (policy included)."""
    sensor = env.unwrapped.session.sensor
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
        stepper = _Stepper(env, policy, steps)
        for _ in range(repeats):
            wall[0] = cpu[0] = 0.0
            rate, cpu_rate = stepper.block(policy)
            fractions.append(wall[0] * rate / steps)
            outside_us.append((steps / cpu_rate - cpu[0]) / steps * 1e6)
    finally:
        sensor.measure = inner
    return float(np.median(fractions)), float(np.median(outside_us))


def run(quick: bool) -> dict:
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # "on one core"
    try:
        env = gym.make("psvs_sim/Servo-v1")
        policy = psvs_sim.PBVSPolicy.for_env(env)
        pose = _pose_rates(env, policy, 100, 3 if quick else 15)
        fraction, outside_us = _sensor_share(env, policy, 100, 3 if quick else 10)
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
        **pose,
        "servo_image_steps_per_s": image,
        "servo_image_steps_per_cpu_s": image_cpu,
        "servo_realtime_factor": run_.summary["realtime_factor"],
        "servo_realtime_factor_cpu": rt_cpu,
        "servo_step_perception_fraction": fraction,
        "servo_pose_step_outside_sensor_us": outside_us,
    }
