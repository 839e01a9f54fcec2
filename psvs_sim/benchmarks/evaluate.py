"""Throughput of ``psvs-sim evaluate``: seeded episodes per wall second with 1 and 2 workers.

The same episodes (the bundled ``quick`` suite, ``pbvs``; 1 seed per variation with
``quick``, else 2, and ``ibvs`` too) run through the local engine, each time with no env
kept from before (each variation's env is built, as in a run):

* ``evaluate_episodes_per_s_1w`` / ``_2w``: episodes over the wall time of the whole run,
  the start of the worker processes included (what a user waits for); with two workers on
  a short run their start-up (imports, the kernels' cache, an env per variation) weighs;
* ``evaluate_speedup_2w_over_1w``: their ratio;
* ``evaluate_steady_episodes_per_s_1w`` / ``_2w`` and ``evaluate_steady_speedup_2w_over_1w``:
  the same from the first finished episode to the last (start-up left out: the rate of a
  long run).
"""

from __future__ import annotations

import time

from psvs_sim.evaluation.controllers import parse_controller_spec
from psvs_sim.evaluation.engines import Task, run_tasks
from psvs_sim.evaluation.episode_envs import close_envs
from psvs_sim.evaluation.suite import load_suite


def _rates(tasks, workers: int) -> tuple[float, float]:
    close_envs()
    finished = []
    t0 = time.perf_counter()
    run_tasks(tasks, lambda _result: finished.append(time.perf_counter()), "local", workers)
    close_envs()
    total = len(tasks) / (finished[-1] - t0)
    steady = (len(tasks) - 1) / (finished[-1] - finished[0])
    return total, steady


def run(quick: bool) -> dict:
    suite = load_suite("quick")
    specs = [parse_controller_spec(c) for c in (("pbvs",) if quick else ("pbvs", "ibvs"))]
    tasks = [Task(ci, v.index, seed, spec, v.scenario, suite.max_episode_steps) for ci, spec in enumerate(specs)
             for v in suite.variations for seed in suite.seeds(1 if quick else 2)]

    run_tasks(tasks[:1], lambda _result: None)  # the kernels compiled or loaded here: no worker's cost
    one, one_steady = _rates(tasks, 1)
    two, two_steady = _rates(tasks, 2)
    return {
        "evaluate_episodes": len(tasks),
        "evaluate_episodes_per_s_1w": one,
        "evaluate_episodes_per_s_2w": two,
        "evaluate_speedup_2w_over_1w": two / one,
        "evaluate_steady_episodes_per_s_1w": one_steady,
        "evaluate_steady_episodes_per_s_2w": two_steady,
        "evaluate_steady_speedup_2w_over_1w": two_steady / one_steady,
    }
