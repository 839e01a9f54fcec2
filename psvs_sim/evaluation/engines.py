"""Where the episodes run: this process, local worker processes, or Ray tasks.

Every engine runs the same :class:`Task` values through the same :func:`execute` and hands
each finished episode to ``on_result`` as soon as it is done (in whatever order they
finish: the run's table puts them in the canonical order). An episode depends only on its
task, so the engine and the number of workers change how fast the rows come, never what
they hold.

* ``local`` (default): ``workers`` processes started with ``spawn`` (no state inherited from
  the parent; safe with MuJoCo's GL contexts and threads), one episode per task, so that a
  Ctrl-C loses only the episodes in flight; ``workers=1`` runs in this process.
* ``ray``: one Ray task per episode (``pip install -e ".[scale]"``), on a local Ray started
  here with ``workers`` CPUs, on the Ray already initialised by the caller, or on the
  cluster at ``ray_address`` (every node needs psvs_sim installed, the same version).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from dataclasses import dataclass

from psvs_sim.errors import InvalidInputError
from psvs_sim.extras import import_extra
from psvs_sim.evaluation.episode import run_episode

ENGINES = ("local", "ray")


@dataclass(frozen=True)
class Task:
    """One episode to run: indices for the table, and what the episode needs."""

    controller: int
    variation: int
    seed: int
    spec: object  # ControllerSpec
    scenario: object  # Scenario
    max_episode_steps: int
    about: tuple = ()  # (key, JSON value) pairs naming the episode, told to a remote controller


def execute(task: Task) -> tuple[int, int, int, dict]:
    """Run one task's episode: (controller index, variation index, seed, measured fields)."""
    return task.controller, task.variation, task.seed, run_episode(task.spec, task.scenario, task.seed,
                                                                   task.max_episode_steps, dict(task.about))


def check_engine(engine: str, workers: int, ray_address: str | None) -> None:
    """Refuse a bad engine choice before any work (Ray missing included)."""
    if engine not in ENGINES:
        raise InvalidInputError(f"--engine must be one of {list(ENGINES)}, got {engine!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidInputError(f"--workers must be an integer >= 1, got {workers!r}")
    if ray_address is not None and engine != "ray":
        raise InvalidInputError("--ray-address needs --engine ray")
    if engine == "ray":
        import_extra("ray", "--engine ray", "Ray", "scale")


def _worker_init() -> None:
    # the parent alone answers Ctrl-C (one line, then it stops the workers)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault("MUJOCO_GL", "egl")


def run_local(tasks: list[Task], workers: int, on_result) -> None:
    if workers == 1 or len(tasks) <= 1:
        for task in tasks:
            on_result(execute(task))
        return

    # the workers start with Ctrl-C ignored (a spawned process keeps an ignored signal ignored),
    # so that not even one still importing prints a traceback
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool = multiprocessing.get_context("spawn").Pool(min(workers, len(tasks)), initializer=_worker_init)
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        for result in pool.imap_unordered(execute, tasks, chunksize=1):
            on_result(result)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


def run_ray(tasks: list[Task], workers: int, on_result, address: str | None = None) -> None:
    import ray  # an optional extra (pip install ray), imported only by the engine that needs it

    started = not ray.is_initialized()
    if started:
        kwargs = {"address": address} if address else {"num_cpus": workers}
        ray.init(**kwargs, log_to_driver=False, logging_level="ERROR", include_dashboard=False,
                 runtime_env={"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}})
    remote = ray.remote(num_cpus=1, max_retries=0)(execute)
    pending = [remote.remote(t) for t in tasks]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                on_result(ray.get(ref))
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()


def run_tasks(tasks: list[Task], on_result, engine: str = "local", workers: int = 1,
              ray_address: str | None = None) -> None:
    """Run ``tasks`` on ``engine``, calling ``on_result`` with each finished episode."""
    if engine == "ray":
        run_ray(tasks, workers, on_result, ray_address)
    else:
        run_local(tasks, workers, on_result)
