"""``psvs-sim evaluate``: controllers x suite variations x seeded episodes, into one folder.

Everything is checked before the first episode: the controller specs, the suite and every
variation's world (the goal reachable, the target in view at the goal), the engine, the
output folder. The folder then holds, written atomically:

* ``run.json`` (schema ``psvs_sim.evaluation_run`` v1): the controllers, the episodes per
  variation, the library versions and the command that repeats the run;
  ``suite.json`` and ``suite_base_scenario.json``: the suite as it ran, self-contained;
  ``scenarios/<variation>.json``: each variation's scenario (``gym.make`` of Servo-v1 with
  it and ``reset(seed=)`` gives one of its episodes again);
* ``episodes.csv`` (:mod:`psvs_sim.evaluation.table`), appended per finished episode;
  ``--resume`` runs only the episodes it does not hold yet;
* when every episode is done: ``episodes.csv`` in the canonical order, ``summary.json``
  (schema ``psvs_sim.evaluation_summary`` v1: per cell, and where each controller breaks),
  ``report.md`` and the plots (:mod:`psvs_sim.evaluation.report`), written into
  ``finish_into`` (the CLI's staging folder, so that they land together) or ``out``.

A ``module:attr`` controller whose module does not import (or holds no controller) does
not stop the run: each of its episodes is recorded as ``controller_import_failed`` with
the message, and a warning line says so at the start.

A remote controller (``tcp://HOST:PORT``, :mod:`psvs_sim.evaluation.ports`) runs in a
process of its own: its port listens and its controller connects after the checks and
before anything is written; the run then needs the local engine and one worker.
"""

from __future__ import annotations

import os
import shlex
from pathlib import Path

from psvs_sim.errors import ConfigError, InvalidInputError, PsvsSimError
from psvs_sim.evaluation import table
from psvs_sim.evaluation.controllers import ControllerImportError, parse_controller_spec, unavailable_spec
from psvs_sim.evaluation.engines import Task, check_engine, run_tasks
from psvs_sim.evaluation.episode_envs import close_envs
from psvs_sim.evaluation.ports import RemoteControllers, check_remote_engine
from psvs_sim.evaluation.report import write_report
from psvs_sim.evaluation.suite import load_suite, save_suite
from psvs_sim.evaluation.summary import breakpoints, jsonable, summarize
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.progress import Progress, note
from psvs_sim.provenance import library_versions
from psvs_sim.sim.session import build_session

RUN_SCHEMA, SUMMARY_SCHEMA, SCHEMA_VERSION = "psvs_sim.evaluation_run", "psvs_sim.evaluation_summary", 1
SUMMARY_UNITS = {"convergence_time": "s", "final_position_error": "mm", "final_orientation_error": "deg",
                 "success_rate": "0..1", "sweep_value": "the unit in the axis name"}


def check_worlds(suite) -> None:
    """Build every distinct world of the suite once: an unreachable goal or a target out of
    view is a suite error naming the variation, before any episode."""
    seen = set()
    for v in suite.variations:
        key = repr(v.scenario.to_dict())
        if key in seen:
            continue
        seen.add(key)
        try:
            build_session(v.scenario, track_peaks=False).close()
        except PsvsSimError as exc:
            raise ConfigError(f"suite {suite.name!r}, variation {v.name}: {exc}") from None


def episode_row(controller: str, variation, seed: int, measured: dict) -> dict:
    """One row of ``episodes.csv``: the episode's controller, variation and seed, and what it measured."""
    return {"controller": controller, "variation": variation.name, "axis": variation.axis,
            "sweep_value": variation.value, "seed": seed, **measured}


def suite_tasks(spec, controller: int, suite, seeds, skip=frozenset()) -> list[Task]:
    """The episodes of ``spec`` (index ``controller`` of the run) on every variation of
    ``suite`` from ``seeds``, but those whose (spec text, variation name, seed) is in ``skip``."""
    return [Task(controller, v.index, seed, spec, v.scenario, suite.max_episode_steps,
                 (("variation", v.name), ("axis", v.axis), ("sweep_value", v.value)))
            for v in suite.variations for seed in seeds if (spec.text, v.name, seed) not in skip]


def _plan_record(suite, specs, episodes: int) -> dict:
    """What a resumed run must share with the run it continues."""
    return {"suite": {**suite.record, "base_scenario": suite.base.to_dict()},
            "controllers": [s.text for s in specs], "episodes_per_variation": episodes}


def _specs(controllers: list[str]) -> list:
    """The parsed specs; a controller that cannot be imported becomes an unavailable spec."""
    specs = []
    for text in controllers:
        try:
            specs.append(parse_controller_spec(text))
        except ControllerImportError as exc:
            note("evaluate", f"warning: {exc}; its episodes are recorded as controller_import_failed")
            specs.append(unavailable_spec(text, exc))
    return specs


def evaluate(suite_ref, controllers: list[str], out, episodes: int | None = None, workers: int | None = 1,
             engine: str = "local", ray_address: str | None = None, resume: bool = False, progress: bool = True,
             finish_into=None, remote: RemoteControllers | None = None) -> dict:
    """Run (or ``resume``) an evaluation into ``out`` (module docstring); returns
    ``{"paths": [...], "cells": [...], "breakpoints": {...}, "episodes": n}``. ``workers``
    None: the CPU count, or 1 with a remote controller; ``remote``: the options of the
    remote controllers' ports (default :class:`RemoteControllers`'s)."""
    if not controllers:
        raise InvalidInputError("give at least one --controller")
    specs = _specs(controllers)
    names = [s.text for s in specs]
    if len(set(names)) != len(names):
        raise InvalidInputError(f"a controller is given twice: {names}")
    if workers is None:
        workers = 1 if any(s.kind == "tcp" for s in specs) else os.cpu_count() or 1
    check_remote_engine(specs, engine, workers)  # first: a tcp controller needs no Ray
    check_engine(engine, workers, ray_address)
    remote = RemoteControllers() if remote is None else remote
    suite = load_suite(suite_ref)
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1):
        raise InvalidInputError(f"--episodes must be an integer >= 1, got {episodes!r}")
    n = suite.episodes_per_variation if episodes is None else episodes
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"--out {out} exists and is not a folder")
    csv_path, run_path = out / "episodes.csv", out / "run.json"
    plan = _plan_record(suite, specs, n)
    if resume:
        if not run_path.is_file() or not csv_path.is_file():
            raise InvalidInputError(f"--resume: {out} holds no run to continue (run.json and episodes.csv)")
        before = require(read_json_document(run_path, RUN_SCHEMA, (SCHEMA_VERSION,)), "plan", str(run_path))
        for key in plan:
            if before.get(key) != plan[key]:
                raise InvalidInputError(f"--resume: the run in {out} has other {key.replace('_', ' ')} than this "
                                        "command; give the same --suite, --controller and --episodes")
    elif csv_path.exists() or run_path.exists():
        raise InvalidInputError(f"{out} already holds a run: --resume continues it, or choose another --out")
    check_worlds(suite)

    ctrl_index = {c: i for i, c in enumerate(names)}
    var_index = {v.name: v.index for v in suite.variations}
    seeds = suite.seeds(n)
    done = {}
    if resume:
        for r in table.read_rows(csv_path):
            key = (r["controller"], r["variation"], r["seed"])
            if r["controller"] not in ctrl_index or r["variation"] not in var_index or r["seed"] not in seeds:
                raise InvalidInputError(f"--resume: {csv_path} holds an episode of no part of this run: {key}")
            if key in done:
                raise InvalidInputError(f"--resume: {csv_path} holds the episode {key} twice")
            done[key] = r
    tasks = [t for ci, spec in enumerate(specs) for t in suite_tasks(spec, ci, suite, seeds, done)]
    rows = list(done.values())
    bar = None

    def finished(result) -> None:
        ci, vi, seed, measured = result
        row = episode_row(names[ci], suite.variations[vi], seed, measured)
        log.append(row)
        rows.append(row)
        ports.finished(specs[ci])
        if bar is not None:
            bar.update()

    try:
        # the remote controllers connect before anything is written: a Ctrl-C while waiting leaves no run
        with remote.listening(tasks) as ports:
            if resume:
                table.write_rows(csv_path, done.values())  # drops a torn last line before appending
            else:
                out.mkdir(parents=True, exist_ok=True)
                save_suite(out / "suite.json", suite.record, suite.base)
                for v in suite.variations:
                    v.scenario.save(out / "scenarios" / f"{v.name}.json")
                repeat = shlex.join(["psvs-sim", "evaluate", "--suite", str(out / "suite.json"),
                                     *(a for c in names for a in ("--controller", c)), "--episodes", str(n),
                                     "--out", "NEW_FOLDER"])
                write_json_document(run_path, RUN_SCHEMA, SCHEMA_VERSION, {"episodes_per_variation": "episodes"}, {
                    "plan": plan, "suite_file": "suite.json", "engine": engine, "workers": workers,
                    "versions": library_versions(("ray",) if engine == "ray" else ()), "command": repeat})
            bar = Progress("evaluate", len(specs) * len(suite.variations) * len(seeds), len(done), "episodes") if progress else None
            with table.EpisodeLog(csv_path) as log:
                run_tasks(tasks, finished, engine, workers, ray_address)
    finally:
        if bar is not None:
            bar.close()
        close_envs()

    rows.sort(key=lambda r: (ctrl_index[r["controller"]], var_index[r["variation"]], r["seed"]))
    final = out if finish_into is None else Path(finish_into)
    paths = [table.write_rows(final / "episodes.csv", rows)]
    rows = table.read_rows(paths[0])  # the values the file holds: a resumed run summarises the same numbers
    cells = summarize(rows, names, suite.variations)
    breaks = breakpoints(cells, names, suite.axes)
    paths.append(write_json_document(final / "summary.json", SUMMARY_SCHEMA, SCHEMA_VERSION, SUMMARY_UNITS, jsonable({
        "suite": suite.name, "controllers": names, "episodes_per_variation": n, "cells": cells,
        "breakpoints": breaks})))

    repeat = read_json_document(run_path, RUN_SCHEMA, (SCHEMA_VERSION,))["command"]
    paths += write_report(final, suite, names, rows, cells, breaks, n, repeat)
    return {"paths": paths, "cells": cells, "breakpoints": breaks, "episodes": len(rows)}
