"""Teaching by showing: accuracy of teaching and replay, timing, and the feed-forward's effect.

Figures (each from full runs of ``psvs-sim teach`` / ``psvs-sim replay`` code, fast sensor
path with the default noise):

* ``teach_{shape}_rms_error_mm`` / ``_max_error_mm``: recorded vs the TOB's true pose.
* ``replay_{shape}_rms_error_mm`` / ``_max_error_mm`` / ``_rms_orientation_error_deg``:
  tracked tool vs recorded path; ``replay_{shape}_peak_{velocity,acceleration}_ratio`` (the
  arm's) and ``replay_{shape}_reference_peak_jerk_ratio`` (the streamed reference's).
* ``replay_trapezium_realtime_factor``: simulated / wall time of the replay run (median).
* ``teach_servo_tracking_rms_mm_{feedforward,pbvs_only}`` and their ratio: how far the
  moving TOB is from the servo goal with and without the target-velocity feed-forward.
* ``teach_record_cycle_s``, ``replay_cycle_s``: the cycles in simulated time.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from psvs_sim.teach.replay import run_replay
from psvs_sim.teach.replay_plan import plan_replay, replay_setup
from psvs_sim.teach.teach import run_teach, teach_setup


def _teach(shape: str, seed: int = 0, feedforward: bool = True):
    setup = teach_setup(shape, seed=seed, feedforward=feedforward)
    try:
        return run_teach(setup, progress=False)
    finally:
        setup.servo.close()


def _replay(taught):
    kin, world, T_ft, T_tt, q_seed = replay_setup(taught)
    plan = plan_replay(taught, kin, T_ft, T_tt, q_seed)
    return plan, kin, world, run_replay(plan, world, kin).summary


def run(quick: bool) -> dict:
    out: dict = {}
    shapes = ("trapezium",) if quick else ("trapezium", "circle", "curve")
    for shape in shapes:
        run = _teach(shape)
        s = run.summary
        out[f"teach_{shape}_rms_error_mm"] = s["teach_rms_error_mm"]
        out[f"teach_{shape}_max_error_mm"] = s["teach_max_error_mm"]
        out[f"teach_{shape}_lost_cycles"] = s["lost_cycles"]
        plan, kin, world, r = _replay(run.taught)
        for key in ("rms_error_mm", "max_error_mm", "rms_orientation_error_deg", "peak_velocity_ratio",
                    "peak_acceleration_ratio", "reference_peak_jerk_ratio"):
            out[f"replay_{shape}_{key}"] = r[key]
        if shape == "trapezium":
            out["teach_record_cycle_s"] = s["record_cycle_s"]
            out["teach_record_times_on_grid"] = s["record_times_on_grid"]
            out["replay_cycle_s"] = r["replay_cycle_s"]
            out["teach_servo_tracking_rms_mm_feedforward"] = s["servo_tracking_rms_mm"]
            factors = [r["realtime_factor"]]
            for _ in range(0 if quick else 2):
                factors.append(run_replay(plan, world, kin).summary["realtime_factor"])
            out["replay_trapezium_realtime_factor"] = statistics.median(factors)
            t0 = time.perf_counter()
            plain = _teach(shape, feedforward=False).summary
            out["teach_servo_tracking_rms_mm_pbvs_only"] = plain["servo_tracking_rms_mm"]
            out["teach_feedforward_tracking_ratio"] = s["servo_tracking_rms_mm"] / plain["servo_tracking_rms_mm"]
            out["teach_trapezium_realtime_factor"] = plain["simulated_time_s"] / (time.perf_counter() - t0)
    return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in out.items()}
