"""``psvs-sim tune``: a controller's parameters searched with Optuna over an evaluation suite.

Every trial runs the suite's episodes (every variation, the same seeds for every trial:
paired comparisons) with the trial's parameters, and scores them with an objective
(:mod:`.objective`). The study lives in a storage (default ``OUT/study.journal``: Optuna's
journal file, which several processes on one machine or a shared file system may use at
once): running the same command again, in this process or another, continues the study
until it holds ``trials`` complete trials. The study records what it searches (controller,
space, suite, objective, episodes): a storage that holds a study of the same name searching
something else is refused.

Engines: ``optuna`` runs the trials here, one after the other (each trial's episodes on
``workers`` processes); ``ray`` runs them as Ray Tune trials with its Optuna search
(``OptunaSearch`` on the same storage), ``workers`` at a time, on a local Ray or the cluster at
``ray_address``.

At the end (:mod:`.report`): ``best.json``, ``trials.csv``, ``history.png`` and
``importance.png`` from the whole study.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, replace
from pathlib import Path

from psvs_sim.errors import InvalidInputError
from psvs_sim.extras import import_extra
from psvs_sim.evaluation.controllers import controller_parameters, parse_controller_spec, with_parameters
from psvs_sim.evaluation.engines import run_tasks
from psvs_sim.evaluation.run import check_worlds, episode_row, suite_tasks
from psvs_sim.evaluation.suite import load_suite
from psvs_sim.evaluation.summary import jsonable, summarize
from psvs_sim.progress import Progress
from psvs_sim.tuning.objective import check_objective, objective_value
from psvs_sim.tuning.report import write_report
from psvs_sim.tuning.space import load_space, space_record

ENGINES = ("optuna", "ray")
STUDY_ATTR = "psvs_sim_tune"
DEFAULT_STUDY = "psvs_sim"
METRIC = "objective"


def optuna_module():
    return import_extra("optuna", "psvs-sim tune", "Optuna", "tune")


@dataclass(frozen=True)
class TuneRun:
    """What every trial shares: the controller spec, the space, the suite, the objective."""

    spec: object  # ControllerSpec
    dims: tuple
    suite: object  # Suite
    objective: str
    episodes: int
    workers: int = 1
    suite_ref: str = ""  # the suite as the command named it (a bundled name or a file)

    def baseline(self) -> dict | None:
        """The parameters the controller spec runs with as given (its values, else the
        defaults), if the space holds them: the study's first trial, the one the best is
        compared with; ``None`` if they lie outside the space."""
        given = {**{n: p.default for n, p in controller_parameters(self.spec).items()}, **dict(self.spec.params)}
        values = {d.name: given[d.name] for d in self.dims}
        return values if all(d.holds(values[d.name]) for d in self.dims) else None

    def identity(self) -> dict:
        return {"controller": self.spec.text, "space": space_record(self.dims),
                "suite": {**self.suite.record, "base_scenario": self.suite.base.to_dict()},
                "objective": self.objective, "episodes_per_variation": self.episodes}

    @property
    def time_limit_s(self) -> float:
        return self.suite.max_episode_steps * self.suite.base.timing.control_dt

    def trial(self, values: dict) -> tuple[float, str, list[dict]]:
        """Run the suite with the parameters ``values``: (objective, the spec, the cells)."""
        spec = with_parameters(self.spec, values)
        rows = []
        variations = self.suite.variations
        run_tasks(suite_tasks(spec, 0, self.suite, self.suite.seeds(self.episodes)),
                  lambda r: rows.append(episode_row(spec.text, variations[r[1]], r[2], r[3])), "local", self.workers)
        return objective_value(self.objective, rows, self.time_limit_s), spec.text, summarize(rows, [spec.text], variations)


def prepare(controller: str, space, suite_ref, objective: str = "success-then-time", episodes: int | None = None,
            workers: int = 1) -> TuneRun:
    """Parse and check everything a study needs, before any trial."""
    spec = parse_controller_spec(controller)
    params = controller_parameters(spec)
    if not params:
        raise InvalidInputError(f"controller {spec.text!r} has no parameters to tune (tune sets those of the built-in "
                                "controllers and of a module:attr controller class)")
    dims = load_space(space, params)
    check_objective(objective)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidInputError(f"--workers must be an integer >= 1, got {workers!r}")
    suite = load_suite(suite_ref)
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1):
        raise InvalidInputError(f"--episodes must be an integer >= 1, got {episodes!r}")
    check_worlds(suite)
    return TuneRun(spec, dims, suite, objective, suite.episodes_per_variation if episodes is None else episodes, workers,
                   str(suite_ref))


def open_study(run: TuneRun, storage_path: Path, study_name: str, seed: int):
    """The study in the journal at ``storage_path`` (created, or loaded if it searches the same)."""
    optuna = optuna_module()
    from optuna.storages import JournalStorage  # optional extra (tune): imported only when used
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if storage_path.exists() and not storage_path.is_file():
        raise InvalidInputError(f"--storage {storage_path} is not a file")
    try:
        storage = JournalStorage(JournalFileBackend(str(storage_path)))
        names = [s.study_name for s in optuna.get_all_study_summaries(storage)]
    except Exception as exc:  # a file of anything else fails in the journal's own ways
        raise InvalidInputError(f"--storage {storage_path} is not an Optuna journal: {type(exc).__name__}: {exc}") from None
    identity = json.loads(json.dumps(jsonable(run.identity())))
    if study_name in names:
        study = optuna.load_study(study_name=study_name, storage=storage)
        before = study.user_attrs.get(STUDY_ATTR)
        if before != identity:
            what = sorted(k for k in identity if not isinstance(before, dict) or before.get(k) != identity[k])
            raise InvalidInputError(f"--storage {storage_path}: its study {study_name!r} searches another "
                                    f"{', '.join(what) or 'thing'} than this command (another study: use another "
                                    "--storage or --study)")
        # A resumed study draws on from where it stands: the seed alone would repeat the
        # first process's draws (its random start-up trials above all).
        study.sampler = optuna.samplers.TPESampler(seed=seed + len(study.trials))
        return study, storage
    study = optuna.create_study(study_name=study_name, storage=storage, direction="maximize",
                                sampler=optuna.samplers.TPESampler(seed=seed))
    study.set_user_attr(STUDY_ATTR, identity)
    return study, storage


def complete_trials(study) -> list:
    optuna = optuna_module()
    return [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]


def tune(run: TuneRun, trials: int, out, storage=None, engine: str = "optuna", ray_address: str | None = None,
         seed: int = 0, study_name: str = DEFAULT_STUDY, progress: bool = True, finish_into=None) -> dict:
    """Run the study until it holds ``trials`` complete trials, then write its report into
    ``finish_into`` (default ``out``); returns ``{"paths": [...], "best": {...}}``."""
    if engine not in ENGINES:
        raise InvalidInputError(f"--engine must be one of {list(ENGINES)}, got {engine!r}")
    if ray_address is not None and engine != "ray":
        raise InvalidInputError("--ray-address needs --engine ray")
    if engine == "ray":
        import_extra("ray.tune", "--engine ray", "Ray Tune", "scale")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise InvalidInputError(f"--trials must be an integer >= 1, got {trials!r}")
    if not study_name:
        raise InvalidInputError("--study must be a non-empty name")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"--out {out} exists and is not a folder")
    storage_path = Path(storage) if storage is not None else out / "study.journal"
    if storage is None:
        out.mkdir(parents=True, exist_ok=True)
    study, journal = open_study(run, storage_path, study_name, seed)
    left = trials - len(complete_trials(study))
    extra_cells = {}
    if left > 0:
        if engine == "ray":
            extra_cells = _run_ray(run, left, journal, study_name, seed, len(study.trials), out, ray_address)
        else:
            _run_optuna(run, study, trials, left, progress)
    final = out if finish_into is None else Path(finish_into)
    return write_report(final, study, run, extra_cells, storage_path)


def _suggest(trial, dim):
    if dim.kind == "choice":
        return trial.suggest_categorical(dim.name, list(dim.choices))
    if dim.kind == "int":
        return trial.suggest_int(dim.name, int(dim.low), int(dim.high), log=dim.log)
    return trial.suggest_float(dim.name, dim.low, dim.high, log=dim.log)


def _run_optuna(run: TuneRun, study, trials: int, left: int, progress: bool) -> None:
    optuna = optuna_module()

    def objective(trial) -> float:
        values = {d.name: _suggest(trial, d) for d in run.dims}
        value, spec_text, cells = run.trial(values)
        trial.set_user_attr("controller", spec_text)
        trial.set_user_attr("cells", jsonable(cells))
        return value

    bar = Progress("tune", trials, len(complete_trials(study)), "trials", enabled=progress)

    def shown(study, trial) -> None:
        if trial.state == optuna.trial.TrialState.COMPLETE:
            best = study.best_trial
            params = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in trial.params.items())
            # other processes sharing the storage finish trials too: the count is the study's
            bar.update(len(complete_trials(study)) - bar.done,
                       f"{params} -> {trial.value:.4f} (best {best.value:.4f}, trial {best.number})")

    default = run.baseline()
    if default is not None:  # skipped when a trial (of any process) has it already
        study.enqueue_trial(default, skip_if_exists=True)
    stop = optuna.study.MaxTrialsCallback(trials, states=(optuna.trial.TrialState.COMPLETE,))
    with bar:
        study.optimize(objective, n_trials=left, callbacks=[shown, stop], catch=())


def _ray_trainable(config: dict, run: TuneRun) -> None:
    from ray import tune  # optional extra (scale): only the Ray Tune engine needs it

    value, spec_text, cells = run.trial(config)
    tune.report({METRIC: value, "controller": spec_text, "cells": json.dumps(jsonable(cells))})


def _run_ray(run: TuneRun, left: int, journal, study_name: str, seed: int, drawn: int, out: Path,
             ray_address) -> dict:
    """Ray Tune trials on the study's storage (``drawn`` trials in it so far, see
    :func:`open_study`); returns the cells of each trial by its controller spec."""
    # Ray's console reporter prints its configuration box even at verbose=0.
    os.environ.setdefault("AIR_VERBOSITY", "0")

    import ray  # optional extra (scale): only the Ray Tune engine needs it
    from ray import tune
    from ray.tune.search.optuna import OptunaSearch

    started = not ray.is_initialized()
    if started:
        kwargs = {"address": ray_address} if ray_address else {"num_cpus": run.workers}
        ray.init(**kwargs, log_to_driver=False, logging_level="ERROR", include_dashboard=False,
                 runtime_env={"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}})
    default = run.baseline()
    try:
        search = OptunaSearch(space={d.name: d.distribution() for d in run.dims}, metric=METRIC, mode="max",
                              storage=journal, study_name=study_name, seed=seed + drawn,
                              points_to_evaluate=[default] if drawn == 0 and default else None)
        one = replace(run, workers=1)
        tuner = tune.Tuner(tune.with_resources(tune.with_parameters(_ray_trainable, run=one), {"cpu": 1}),
                           tune_config=tune.TuneConfig(search_alg=search, num_samples=left,
                                                       max_concurrent_trials=run.workers),
                           run_config=tune.RunConfig(storage_path=str((out / "ray_results").resolve()),
                                                     name=study_name, verbose=0))
        grid = tuner.fit()
        cells = {}
        for result in grid:
            if result.error is None and result.metrics and METRIC in result.metrics:
                cells[result.metrics["controller"]] = json.loads(result.metrics["cells"])
        return cells
    finally:
        if started:
            ray.shutdown()
