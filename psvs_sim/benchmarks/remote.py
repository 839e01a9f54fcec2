"""The robot server on the loopback (``psvs-sim serve`` in a subprocess, paradigm 1).

* ``remote_lockstep_round_trip_ms_p50`` / ``_p99``: one ``act`` -> observation round trip
  of a lockstep client (one control cycle simulated in the server included), and
  ``remote_lockstep_step_ms_p50``, the same cycle of Servo-v1 in-process in this run, with
  ``remote_round_trip_over_step`` their ratio (what the socket and JSON add).
* ``remote_realtime_{5,40}ms_*``: a realtime server (28 ms cycle, warmed up by a first
  connection) and a client that answers each newest observation after 5 ms or 40 ms of work: ``deadline_misses``, ``cycles``,
  ``miss_ratio``, ``watchdog_trips`` and the server's ``cycle_jitter_ms_p50`` / ``_p99``
  (how late each cycle started against its schedule).
"""

from __future__ import annotations

import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

from psvs_sim.remote import Client  # importing psvs_sim registers the envs

SERVE = "import sys; from psvs_sim.cli import main; sys.exit(main(sys.argv[1:]))"


def _server(mode: str):
    proc = subprocess.Popen([sys.executable, "-c", SERVE, "serve", "--scenario", "paradigm1", "--mode", mode],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    return proc, int(proc.stdout.readline())


def _stop(proc) -> None:
    proc.terminate()
    proc.wait(30)


def _lockstep(cycles: int) -> dict:
    action = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    proc, port = _server("lockstep")
    try:
        c = Client(("127.0.0.1", port), timeout_s=300)
        obs = c.reset(seed=0)
        c.act(obs["cycle"], action)  # the server's first step may compile kernels
        rtt = []
        for k in range(1, cycles + 1):
            t = time.perf_counter()
            c.act(k, action)
            rtt.append(time.perf_counter() - t)
        c.close()
    finally:
        _stop(proc)
    env = gym.make("psvs_sim/Servo-v1", scenario="paradigm1")
    env.reset(seed=0)
    env.step(action)
    step = []
    for _ in range(cycles):
        t = time.perf_counter()
        env.step(action)
        step.append(time.perf_counter() - t)
    env.close()
    r50, r99, s50 = np.percentile(rtt, 50) * 1e3, np.percentile(rtt, 99) * 1e3, np.percentile(step, 50) * 1e3
    return {"remote_lockstep_round_trip_ms_p50": r50, "remote_lockstep_round_trip_ms_p99": r99,
            "remote_lockstep_step_ms_p50": s50, "remote_round_trip_over_step": r50 / s50,
            "remote_lockstep_cycles": cycles}


def _realtime(answer_s: float, cycles: int) -> dict:
    proc, port = _server("realtime")
    try:
        warm = Client(("127.0.0.1", port), timeout_s=300)  # the server's first cycles may compile kernels
        obs = warm.reset(seed=0)
        while obs["cycle"] < 5:
            obs = warm.newest()
        warm.close()
        c = Client(("127.0.0.1", port), timeout_s=300)
        obs = c.reset(seed=0)
        while obs["cycle"] < cycles and not (obs["terminated"] or obs["truncated"]):
            time.sleep(answer_s)  # the controller's work
            c.send_act(obs["cycle"], [0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
            obs = c.newest()
        t = c.close()["timing"]
    finally:
        _stop(proc)
    name = f"remote_realtime_{answer_s * 1e3:.0f}ms"
    return {f"{name}_cycles": t["cycles"], f"{name}_deadline_misses": t["deadline_misses"],
            f"{name}_miss_ratio": t["deadline_misses"] / max(t["cycles"], 1),
            f"{name}_watchdog_trips": t["watchdog_trips"], f"{name}_late_commands": t["late_commands"],
            f"{name}_cycle_jitter_ms_p50": t["cycle_jitter_ms"]["p50"],
            f"{name}_cycle_jitter_ms_p99": t["cycle_jitter_ms"]["p99"]}


def run(quick: bool) -> dict:
    out = _lockstep(100 if quick else 400)
    for answer_s in (0.005, 0.040):
        out.update(_realtime(answer_s, 50 if quick else 300))
    return out
