"""A study's report: ``best.json``, ``trials.csv``, ``history.png``, ``importance.png``."""

from __future__ import annotations

import math
import shlex
from pathlib import Path

from matplotlib.figure import Figure

from psvs_sim.evaluation.controllers import with_parameters
from psvs_sim.fileio import atomic_write_csv, atomic_write_figure, write_json_document
from psvs_sim.provenance import library_versions

BEST_SCHEMA, SCHEMA_VERSION = "psvs_sim.tune_best", 1
BEST_UNITS = {"objective": "the objective's (tune --objective)", "convergence_time": "s",
              "final_position_error": "mm", "final_orientation_error": "deg", "success_rate": "0..1",
              "duration": "s"}


def _spec_text(run, trial) -> str:
    """The controller spec of a trial (recorded by the optuna engine; rebuilt for Ray's)."""
    return trial.user_attrs.get("controller") or with_parameters(run.spec, trial.params).text


def _trial_cells(run, trial, extra_cells: dict):
    """A trial's evaluate cells: its user attribute (optuna engine) or Ray's result."""
    return trial.user_attrs.get("cells") or extra_cells.get(_spec_text(run, trial))


def write_report(folder: Path, study, run, extra_cells: dict, storage_path: Path) -> dict:
    """Write the report of ``study`` (every complete trial in its storage) into ``folder``."""
    import optuna  # optional extra (tune): imported only when used

    trials = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    names = [d.name for d in run.dims]
    best = study.best_trial
    best_spec, cells = _spec_text(run, best), _trial_cells(run, best, extra_cells)
    rows = []
    for t in trials:
        c = _trial_cells(run, t, extra_cells) or []
        n = sum(cell["episodes"] for cell in c)
        k = sum(cell["successes"] for cell in c)
        rows.append([t.number, t.value, *(t.params.get(n_) for n_ in names),
                     _spec_text(run, t),
                     k / n if n else math.nan, (t.duration.total_seconds() if t.duration else math.nan)])
    default = run.baseline()
    baseline = next((t for t in trials if t.params == default), None)
    paths = [atomic_write_csv(folder / "trials.csv", ["trial", "objective", *names, "controller", "success_rate",
                                                      "duration_s"], rows)]
    paths.append(write_json_document(folder / "best.json", BEST_SCHEMA, SCHEMA_VERSION, BEST_UNITS, {
        "best": {"trial": best.number, "objective": best.value, "parameters": best.params, "controller": best_spec,
                 "cells": cells},
        # the spec as given (its defaults), when the space holds it: what tuning gained over it
        "baseline": None if baseline is None else {
            "trial": baseline.number, "objective": baseline.value, "parameters": baseline.params,
            "controller": _spec_text(run, baseline), "cells": _trial_cells(run, baseline, extra_cells),
            "objective_gain": best.value - baseline.value},
        "study": {"name": study.study_name, "storage": str(storage_path), "complete_trials": len(trials),
                  **run.identity()},
        "versions": library_versions(("optuna",)),
        "evaluate": f"psvs-sim evaluate --controller {best_spec} --suite {shlex.quote(run.suite_ref)} "
                    f"--episodes {run.episodes} --out FOLDER"}))
    paths.append(_history_plot(folder / "history.png", trials, study.study_name,
                               None if baseline is None else baseline.value))
    paths.append(_importance_plot(folder / "importance.png", study, names))
    return {"paths": paths, "best": {"trial": best.number, "objective": best.value, "parameters": best.params,
                                     "controller": best_spec}, "trials": len(trials)}


def _history_plot(path: Path, trials, name: str, baseline: float | None) -> Path:
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    x = [t.number for t in trials]
    y = [t.value for t in trials]
    best, so_far = -math.inf, []
    for v in y:
        best = max(best, v)
        so_far.append(best)
    ax.plot(x, y, "o", ms=4, label="trial")
    ax.step(x, so_far, where="post", color="C3", label="best so far")
    if baseline is not None:
        ax.axhline(baseline, color="0.5", ls="--", lw=1, label="the default (trial 0)")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective")
    ax.set_title(f"study {name}: {len(trials)} trials")
    ax.legend(loc="lower right")
    return atomic_write_figure(path, fig)


def _importance_plot(path: Path, study, names: list[str]) -> Path:
    """fANOVA importances (Optuna's default evaluator); one parameter has all of it."""
    import optuna  # optional extra (tune): imported only when used

    if len(names) == 1:
        importance = {names[0]: 1.0}
        note = "one parameter"
    else:
        try:
            importance = optuna.importance.get_param_importances(study)
            note = "fANOVA"
        except (RuntimeError, ValueError) as exc:  # too few trials, or every trial scored the same
            importance, note = {n: math.nan for n in names}, f"not computable: {exc}"
    fig = Figure(figsize=(6, 1.2 + 0.5 * len(names)), layout="constrained")
    ax = fig.subplots()
    keys = list(importance)
    ax.barh(keys, [0.0 if math.isnan(importance[k]) else importance[k] for k in keys], color="C0")
    ax.set_xlim(0, 1)
    ax.set_xlabel("importance")
    ax.set_title(f"parameter importance ({note})")
    return atomic_write_figure(path, fig)
