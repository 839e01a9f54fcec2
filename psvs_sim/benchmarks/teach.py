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
* ``replay_plan_ms_per_sample_{1,4,16}x`` (and ``_cpu_``): planning time (``plan_replay``,
  median) per taught sample of the taught trapezium concatenated 1, 4 and 16 times
  (:func:`concatenated`), ``replay_plan_per_sample_ratio_16x_over_1x`` (1 when linear), and
  ``replay_plan_peak_mib_{k}x`` / ``replay_plan_peak_kib_per_sample_{k}x``: the planning's
  peak of traced memory (``tracemalloc``, NumPy's arrays included; a run of its own, as
  tracing slows the Python).
"""

from __future__ import annotations

import statistics
import time
import tracemalloc

import numpy as np

from psvs_sim.pathfile import TaughtPath
from psvs_sim.teach.replay import run_replay
from psvs_sim.teach.replay_plan import plan_replay, replay_setup
from psvs_sim.teach.teach import run_teach, teach_setup

#: How many times the taught trapezium is concatenated for the planning figures.
PLAN_REPEATS = (1, 4, 16)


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


def concatenated(taught: TaughtPath, k: int) -> TaughtPath:
    """``taught`` ``k`` times over, each copy one record cycle after the last sample of the one
    before (the trapezium starts and ends at the servo goal: the seams are a few tenths of a
    millimetre of recorded noise)."""
    span = taught.t_s[-1] - taught.t_s[0] + taught.record_cycle_s
    t = np.concatenate([taught.t_s + i * span for i in range(k)])
    return TaughtPath(t, np.tile(taught.states, (k, 1)), taught.record_cycle_s, taught.provenance)


def _planning(taught: TaughtPath, quick: bool) -> dict:
    kin, _, T_ft, T_tt, q_seed = replay_setup(taught)
    plan_replay(taught, kin, T_ft, T_tt, q_seed)  # the kernels loaded, the caches warm
    out: dict = {}
    for k in PLAN_REPEATS:
        path = concatenated(taught, k)
        wall, cpu = [], []
        for _ in range(1 if quick and k > 1 else (5 if k == 1 else 3)):
            t0, c0 = time.perf_counter(), time.process_time()
            plan_replay(path, kin, T_ft, T_tt, q_seed)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        out[f"replay_plan_ms_per_sample_{k}x"] = 1000.0 * statistics.median(wall) / len(path)
        out[f"replay_plan_cpu_ms_per_sample_{k}x"] = 1000.0 * statistics.median(cpu) / len(path)
        tracemalloc.start()
        try:
            plan_replay(path, kin, T_ft, T_tt, q_seed)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        out[f"replay_plan_peak_mib_{k}x"] = peak / 2**20
        out[f"replay_plan_peak_kib_per_sample_{k}x"] = peak / 1024 / len(path)
    last = PLAN_REPEATS[-1]
    out[f"replay_plan_per_sample_ratio_{last}x_over_1x"] = (out[f"replay_plan_ms_per_sample_{last}x"]
                                                           / out["replay_plan_ms_per_sample_1x"])
    out["replay_plan_samples_1x"] = len(taught)
    return out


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
            out.update(_planning(run.taught, quick))
            t0 = time.perf_counter()
            plain = _teach(shape, feedforward=False).summary
            out["teach_servo_tracking_rms_mm_pbvs_only"] = plain["servo_tracking_rms_mm"]
            out["teach_feedforward_tracking_ratio"] = s["servo_tracking_rms_mm"] / plain["servo_tracking_rms_mm"]
            out["teach_trapezium_realtime_factor"] = plain["simulated_time_s"] / (time.perf_counter() - t0)
    return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in out.items()}
