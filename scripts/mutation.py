"""Mutation testing of chosen modules with Cosmic Ray, each against the tests that cover it.

    nice -n 19 python scripts/mutation.py psvs_sim/control/pbvs.py [more modules ...] [--out runs/mutation]

Why Cosmic Ray: it mutates the source file on disk and runs any test command, so it also
mutates the bodies of the ``@njit`` kernels (mutmut 3 instruments undecorated functions
only, which would skip most of optics, perception and control). A mutant of a module that
defines kernels (``psvs_sim.jit.KERNEL_MODULES``) runs its test subset with
``NUMBA_DISABLE_JIT=1``: the kernels run as the same Python (the suites pass that way),
without a 30 s recompilation per mutant (the kernel cache is keyed by those modules'
contents). A mutant of any other module leaves that key alone, so its tests run the compiled
kernels from a cache that the first run of the subset fills (in the copy, removed after).

The mutants are made in a copy of the repository (its tracked files, plus the working
tree's changes), never in this checkout, so a run can go on while one works here. Per
module the script writes ``<module>.sqlite`` (the Cosmic Ray session) and ``summary.json``
into ``--out`` and prints, per module, the mutants, those killed, the survivors explained
as equivalent in ``tests/mutation_equivalents.md`` and the score: killed / (all -
equivalent). Survivors that are not explained are listed with their diffs.

The equivalents file holds one row per equivalent mutant:
``| module | line | operator | mutant | why it changes nothing |`` (``line`` is 1-based; the
operator is Cosmic Ray's name, e.g. ``core/NumberReplacer``; ``mutant`` is the mutated
line's code as in the diff, which is what identifies a row when several mutants share a
line and operator; a ``|`` in it is written ``\|``).
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EQUIVALENTS = REPO / "tests" / "mutation_equivalents.md"

#: The tests that exercise each module: its own unit tests and the tests of its direct users
#: that check numbers (not the slow end-to-end suites).
TESTS = {
    "psvs_sim/teach/resample.py": ["tests/teach/test_teach_resample.py", "tests/teach/test_teach_resample_rotation.py"],
    "psvs_sim/control/pbvs.py": ["tests/control/test_pbvs.py"],
    "psvs_sim/teach/replay.py": ["tests/teach/test_teach_replay.py", "tests/teach/test_teach_replay_rotation.py",
                                 "tests/teach/test_teach_must_show.py"],
    "psvs_sim/teach/streamer.py": ["tests/teach/test_teach_streamer.py", "tests/teach/test_teach_replay.py",
                                   "tests/teach/test_teach_replay_rotation.py", "tests/teach/test_teach_must_show.py"],
    "psvs_sim/control/dls.py": ["tests/control/test_dls.py"],
    "psvs_sim/control/limits.py": ["tests/control/test_limits.py", "tests/control/test_limiter_guard_proof.py",
                                   "tests/control/test_limiter_sampling.py"],
    "psvs_sim/control/policy.py": ["tests/control/test_policy.py", "tests/control/test_ibvs_policy.py"],
    "psvs_sim/control/ibvs.py": ["tests/control/test_ibvs.py", "tests/control/test_ibvs_policy.py"],
    "psvs_sim/sim/actions.py": ["tests/sim/test_actions.py"],
    "psvs_sim/sim/disturbances.py": ["tests/sim/test_disturbances_motions.py", "tests/sim/test_disturbances.py"],
    "psvs_sim/sim/world.py": ["tests/sim/test_world.py"],
    "psvs_sim/sim/report.py": ["tests/sim/test_report.py"],
    "psvs_sim/sim/sensing.py": ["tests/sim/test_sensing.py"],
    "psvs_sim/sim/servo.py": ["tests/sim/test_paradigm1.py", "tests/sim/test_loop.py"],
    "psvs_sim/sim/loop.py": ["tests/sim/test_loop.py", "tests/sim/test_disturbances.py"],
    "psvs_sim/sim/session.py": [
        "tests/sim/test_session.py",
        "tests/scenario/test_scenario.py::test_unreachable_and_unseeable_scenarios_are_refused_before_anything_runs"],
    "psvs_sim/optics/lens.py": ["tests/optics/test_lens.py", "tests/optics/test_tolerances.py"],
    "psvs_sim/optics/tolerances.py": ["tests/optics/test_tolerances_unit.py", "tests/optics/test_tolerances.py"],
    "psvs_sim/optics/kernel_terms.py": ["tests/optics/test_kernel_terms.py", "tests/optics/test_projection.py",
                                        "tests/optics/test_reconstruction.py", "tests/optics/test_tolerances.py"],
    "psvs_sim/optics/config.py": ["tests/optics/test_config.py", "tests/optics/test_kernel_terms.py",
                                  "tests/optics/test_tolerances_unit.py", "tests/optics/test_tolerances.py"],
    "psvs_sim/optics/model_error.py": ["tests/optics/test_model_error.py"],
    "psvs_sim/optics/reconstruction.py": ["tests/optics/test_reconstruction.py"],
    "psvs_sim/optics/refraction.py": ["tests/optics/test_refraction.py"],
    "psvs_sim/optics/mirrors.py": ["tests/optics/test_mirrors.py"],
    "psvs_sim/optics/complex_image.py": ["tests/optics/test_complex_image.py"],
    "psvs_sim/optics/projection.py": ["tests/optics/test_projection.py", "tests/optics/test_tolerances.py",
                                      "tests/optics/test_kernel_terms.py"],
    "psvs_sim/perception/stereo.py": ["tests/perception/test_stereo.py", "tests/perception/test_pose_and_reconstruction.py"],
    "psvs_sim/envs/cache.py": ["tests/envs/test_env_cache.py"],
    "psvs_sim/envs/base.py": ["tests/envs/test_servo_env.py", "tests/envs/test_track_replay_envs.py"],
    "psvs_sim/envs/track.py": ["tests/envs/test_track_replay_envs.py",
                               "tests/envs/test_servo_rewards.py::test_reward_terms_are_the_true_errors_and_sum_to_the_reward"],
    # the rewards' tests without the 20-seed comparison with PBVS (28 s), which asserts an ordering only;
    # the fast, exact checks first (-x stops a killed mutant's run at its first failure)
    "psvs_sim/envs/servo.py": [
        f"tests/envs/test_servo_rewards.py::{t}" for t in (
            "test_reward_terms_are_the_true_errors_and_sum_to_the_reward", "test_reward_weights_scale_their_terms",
            "test_state_observation_at_reset_is_the_new_episodes_truth",
            "test_losing_the_target_costs_the_remaining_steps_at_the_start_error")
    ] + ["tests/envs/test_servo_episode.py", "tests/envs/test_servo_env.py"],
    # the replay tests on the 124-cycle short path first (the default path's rewards test: 3 s)
    "psvs_sim/envs/replay.py": [f"tests/envs/test_track_replay_envs.py::test_replay_{t}" for t in (
        "check_env_and_observation_layout", "reset_starts_on_the_path_with_nothing_earned",
        "observation_and_info_follow_the_simulated_tool_to_the_end_of_the_path", "bad_arguments",
        "observation_space_bounds", "policy_is_the_plans_next_velocity_plus_the_gain_times_the_position_error",
        "success_needs_every_error_below_the_tolerance_and_pays_the_bonus", "default_success_tolerance_is_2_mm",
        "aborts_on_the_first_step_beyond_abort_mm",
        "twist_actions_scale_to_the_given_speeds_in_the_tool_frame", "renders_the_overview_only_in_rgb_array_mode",
        "is_deterministic", "baseline_follows_the_path", "bad_actions", "registered_and_builds_from_a_file")
    ] + ["tests/envs/test_servo_rewards.py::test_replay_reward_terms_are_the_true_tool_errors_and_sum_to_the_reward"],
    "psvs_sim/envs/vector.py": ["tests/envs/test_vector.py"],
    "psvs_sim/perception/result.py": ["tests/perception/test_result.py"],
    "psvs_sim/perception/pattern.py": ["tests/perception/test_pattern_accuracy.py"],
    # its own tests (a file not yet written is skipped), the JSON fields of a Blob, the fast
    # tracker tests on spot images, and the synthetic-image tests of the pattern measurements
    # (disc centroids and areas with an exact truth; not the renders nor the accuracy command):
    # 168 tests, 11 s on the loaded machine (3 s of them the >65535-component frames)
    "psvs_sim/perception/detection.py": [
        "tests/perception/test_detection.py", "tests/perception/test_detection_moments.py",
        "tests/perception/test_bad_input.py", "tests/perception/test_result.py",
        "tests/perception/test_status_and_range.py",
    ] + [f"tests/perception/test_pattern_accuracy.py::{t}" for t in (
        "test_synthetic_pattern_each_circle_and_the_disparity_against_the_truth",
        "test_the_middle_row_is_measured_whatever_the_other_rows_lack_and_only_when_whole",
        "test_rows_of_a_rolled_pattern_split_at_half_the_row_pitch", "test_a_single_circle_in_both_views_is_measured",
        "test_an_image_without_circles_measures_nothing", "test_a_row_longer_than_the_pattern_is_not_its_row",
        "test_a_pattern_described_with_numpy_integers_is_measured", "test_the_pattern_detector_keeps_up_to_128_blobs",
        "test_diameter_under_uneven_lighting", "test_interior_level_is_the_median_of_a_window_centred_on_the_centroid",
        "test_radius_of_a_blob_with_a_dark_centre_is_its_area_radius", "test_radius_of_a_disc_cut_by_the_image_edge",
        "test_the_pattern_detector_takes_blobs_up_to_20000_px")],
    "psvs_sim/perception/tolerance.py": ["tests/perception/test_tolerance.py"],
    "psvs_sim/perception/pipeline.py": ["tests/perception/test_pipeline.py", "tests/perception/test_bad_input.py",
                                        "tests/perception/test_status_and_range.py", "tests/perception/test_scenarios.py"],
    # kernel modules (their mutants run with NUMBA_DISABLE_JIT=1): the kernels' own exact checks first,
    # then the statuses of match (status_and_range, bad_input: 3 s) and the scenes (scenarios: 7 s)
    "psvs_sim/perception/correspondence.py": ["tests/perception/test_candidate_kernels.py",
                                              "tests/perception/test_correspondence_match.py",
                                              "tests/perception/test_status_and_range.py",
                                              "tests/perception/test_bad_input.py", "tests/perception/test_scenarios.py"],
    # without the Monte-Carlo covariance check (20 s; the finite-difference one in test_pose_kernels is exact)
    "psvs_sim/perception/pose.py": ["tests/perception/test_pose_kernels.py"] + [
        f"tests/perception/test_pose_and_reconstruction.py::{t}" for t in (
            "test_fit_and_identity_recover_the_frame_from_shuffled_points", "test_a_triangle_of_the_wrong_size_is_rejected")
    ] + ["tests/perception/test_identity_shortcut.py",
         "tests/perception/test_candidate_kernels.py::test_gate_kernel_equals_its_numpy_statement"],
    "psvs_sim/perception/two_view.py": ["tests/perception/test_two_view.py", "tests/calibration/test_built_psvs.py",
                                        "tests/scenario/test_built_psvs_scenario.py"],
}

#: Operators left out: bitwise and shift operators on floats raise TypeError at once (a
#: mutant every test kills at the cost of a run), and removing a decorator in these modules
#: removes ``@njit`` (the identity under NUMBA_DISABLE_JIT: equivalent by construction) or a
#: ``@dataclass``/``@property`` (an error on first use).
EXCLUDED_OPERATORS = [
    r"core/ReplaceBinaryOperator_.*_(BitOr|BitAnd|BitXor|LShift|RShift)$",
    r"core/ReplaceBinaryOperator_(BitOr|BitAnd|BitXor|LShift|RShift)_.*",
    r"core/RemoveDecorator",
    r"core/VariableReplacer",
    r"core/VariableInserter",
]


def _copy_repository(dest: Path, rev: str | None = None) -> None:
    """The tracked and untracked-but-not-ignored files of this checkout, as they are now, or
    the tree of the commit ``rev``."""
    if rev:
        archive = subprocess.run(["git", "archive", rev], cwd=REPO, check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
        (dest / "psvs_sim" / "models").symlink_to(dest / "models", target_is_directory=True)
        return
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           cwd=REPO, check=True, capture_output=True).stdout.split(b"\0")
    for name in filter(None, files):
        src = REPO / os.fsdecode(name)
        if src.is_file():
            (dest / os.fsdecode(name)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / os.fsdecode(name))
    # psvs_sim.models is the top-level models/ folder (pyproject's package-dir mapping).
    (dest / "psvs_sim" / "models").symlink_to(dest / "models", target_is_directory=True)


def _equivalents() -> list[tuple[str, int, str, str]]:
    rows = []
    if EQUIVALENTS.exists():
        for line in EQUIVALENTS.read_text().splitlines():
            # cells split at unescaped pipes: a mutant's own `|` is written `\|` in the table
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
            if len(cells) >= 5 and cells[1].isdigit():
                rows.append((cells[0].strip("`"), int(cells[1]), cells[2].strip("`"), cells[3].strip("`")))
    return rows


def _mutated_line(diff: str) -> str:
    added = [ln[1:].strip() for ln in (diff or "").splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    return added[0] if added else ""


def _test_command(tests: list[str]) -> list[str]:
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:randomly", "-p", "no:cacheprovider",
            "-m", "not slow", *tests]


def _kernel_modules(work: Path) -> set[str]:
    """``psvs_sim.jit.KERNEL_MODULES`` of the copy, read from its source (importing it would
    import Numba into this process)."""
    tree = ast.parse((work / "psvs_sim" / "jit.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "KERNEL_MODULES" for t in node.targets):
            return set(ast.literal_eval(node.value))
    raise SystemExit("psvs_sim/jit.py defines no KERNEL_MODULES")


def _config(module: str, tests: list[str], timeout: float) -> str:
    command = " ".join(shlex.quote(a) for a in _test_command(tests))
    excluded = ", ".join(json.dumps(e) for e in EXCLUDED_OPERATORS)
    return (f'[cosmic-ray]\nmodule-path = "{module}"\ntimeout = {timeout}\nexcluded-modules = []\n'
            f"test-command = {json.dumps(command)}\n\n[cosmic-ray.distributor]\nname = \"local\"\n\n"
            f"[cosmic-ray.filters.operators-filter]\nexclude-operators = [{excluded}]\n")


def _run(cmd: list[str], cwd: Path, log) -> None:
    tool = Path(sys.executable).parent / cmd[0]  # Cosmic Ray's commands beside this interpreter
    subprocess.run([str(tool), *cmd[1:]], cwd=cwd, check=True, stdout=log, stderr=subprocess.STDOUT)


def sampled(operator: str, occurrence: int, every: int) -> bool:
    """Whether a mutant is in the 1-in-``every`` sample: a fixed hash of its operator and
    occurrence (stable across runs of the same module source)."""
    digest = hashlib.sha256(f"{operator}:{occurrence}".encode()).digest()
    return int.from_bytes(digest[:8], "big") % every == 0


def _skip_unsampled(db: Path, every: int) -> None:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    if every <= 1:
        return
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        for item in list(wdb.pending_work_items):
            m = item.mutations[0]
            if not sampled(m.operator_name, m.occurrence, every):
                wdb.set_result(item.job_id, WorkResult(output="not in the sample", worker_outcome=WorkerOutcome.SKIPPED))


def _results(db: Path, every: int = 1):
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    with use_db(str(db), WorkDB.Mode.open) as wdb:
        for item, result in wdb.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            m = item.mutations[0]
            if not sampled(m.operator_name, m.occurrence, every):
                continue
            yield {
                "line": m.start_pos[0],
                "operator": m.operator_name,
                "occurrence": m.occurrence,
                "killed": result.test_outcome != TestOutcome.SURVIVED,
                "incompetent": result.test_outcome == TestOutcome.INCOMPETENT,
                "diff": result.diff or "",
            }


def _carry_over_kills(db: Path, previous: Path, module_sha: str) -> int:
    """Mark as killed the mutants that ``previous`` (a session of the same, unchanged module)
    killed: tests are only ever added, so they stay killed. Returns how many were carried."""
    from cosmic_ray.work_db import WorkDB, use_db

    old_summary = previous.parent / "summary.json"
    shas = {s["module"]: s.get("module_sha256") for s in json.loads(old_summary.read_text())} if old_summary.exists() else {}
    if not previous.exists() or module_sha not in shas.values():
        return 0
    with use_db(str(previous), WorkDB.Mode.open) as old:
        killed = {(m.operator_name, m.occurrence): r for item, r in old.completed_work_items
                  for m in item.mutations[:1] if r.is_killed and r.test_outcome is not None}
    n = 0
    with use_db(str(db), WorkDB.Mode.open) as new:
        for item in list(new.pending_work_items):
            m = item.mutations[0]
            if (m.operator_name, m.occurrence) in killed:
                new.set_result(item.job_id, killed[(m.operator_name, m.occurrence)])
                n += 1
    return n


def mutate_module(module: str, tests: list[str], work: Path, out: Path, timeout: float,
                  previous: Path | None = None, every: int = 1, resume: bool = False) -> dict:
    name = module.replace("/", ".").removesuffix(".py")
    cfg = out / f"{name}.toml"
    db = out / f"{name}.sqlite"
    tests = [t for t in tests if (work / t.split("::")[0]).exists()]  # an older --rev may lack some
    compiled = module.removeprefix("psvs_sim/") not in _kernel_modules(work)
    os.environ["NUMBA_DISABLE_JIT"] = "0" if compiled else "1"
    cfg.write_text(_config(module, tests, timeout))
    sha = hashlib.sha256((work / module).read_bytes()).hexdigest()
    carried = 0
    with (out / f"{name}.log").open("a" if resume else "w") as log:
        if compiled:  # the unmutated subset once, untimed: it fills the kernel cache the mutants load
            subprocess.run(_test_command(tests), cwd=work, stdout=log, stderr=subprocess.STDOUT)
        if not (resume and db.exists()):
            db.unlink(missing_ok=True)
            _run(["cosmic-ray", "init", str(cfg), str(db)], work, log)
            _run(["cr-filter-operators", str(db), str(cfg)], work, log)
            carried = _carry_over_kills(db, previous / f"{name}.sqlite", sha) if previous else 0
        _skip_unsampled(db, every)
        _run(["cosmic-ray", "baseline", str(cfg)], work, log)
        _run(["cosmic-ray", "exec", str(cfg), str(db)], work, log)
    results = list(_results(db, every))
    equivalents = [e for e in _equivalents() if e[0] == module]
    survivors, explained = [], []
    for r in results:
        if r["killed"]:
            continue
        code = _mutated_line(r["diff"])
        match = any(line == r["line"] and op == r["operator"] and mutant == code for _, line, op, mutant in equivalents)
        (explained if match else survivors).append({**r, "mutant": code})
    killed = sum(r["killed"] for r in results)
    counted = len(results) - len(explained)
    return {
        "module": module,
        "module_sha256": sha,
        "tests": tests,
        "carried_over_kills": carried,
        "sample_one_in": every,
        "mutants": len(results),
        "killed": killed,
        "equivalent": len(explained),
        "survived_unexplained": len(survivors),
        "score": killed / counted if counted else 1.0,
        "survivors": survivors,
    }


def _write_summary(path: Path, summary: dict) -> None:
    """Add (or replace) one module's summary in ``path``."""
    kept = [s for s in (json.loads(path.read_text()) if path.exists() else []) if s["module"] != summary["module"]]
    path.write_text(json.dumps(kept + [summary], indent=1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("modules", nargs="+", help=f"module paths; known test subsets: {', '.join(TESTS)}")
    ap.add_argument("--tests", nargs="+", help="test files for every module given (default: the table TESTS)")
    ap.add_argument("--out", default="runs/mutation", help="where the sessions and summary.json go")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per mutant's test run (a timeout kills it)")
    ap.add_argument("--previous", help="an earlier --out: its kills of an unchanged module are kept, "
                    "only its other mutants run again (tests are only ever added)")
    ap.add_argument("--sample", type=int, default=1, metavar="K",
                    help="test a fixed 1-in-K sample of the mutants (a hash of operator and occurrence)")
    ap.add_argument("--resume", action="store_true", help="go on with the sessions in --out (same tests)")
    ap.add_argument("--rev", help="mutate the tree of this commit (e.g. the score before a change of the tests)")
    args = ap.parse_args(argv)
    os.nice(max(0, 19 - os.nice(0)))  # a shared machine: the lowest priority
    os.environ.setdefault("MUJOCO_GL", "egl")
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    for m in args.modules:
        if m not in TESTS and not args.tests:
            ap.error(f"no test subset known for {m}: give --tests")
        if not (REPO / m).is_file():
            ap.error(f"no such module file: {m}")
    with tempfile.TemporaryDirectory(prefix="psvs_mutation_") as tmp:
        work = Path(tmp)
        _copy_repository(work, args.rev)
        os.environ["NUMBA_CACHE_DIR"] = str(work / ".numba_cache")
        for m in args.modules:
            previous = Path(args.previous).resolve() if args.previous else None
            s = mutate_module(m, args.tests or TESTS[m], work, out, args.timeout, previous, args.sample, args.resume)
            sample = f" (1 in {args.sample} sampled)" if args.sample > 1 else ""
            print(f"{m}: {s['mutants']} mutants{sample}, {s['killed']} killed, {s['equivalent']} equivalent, "
                  f"{s['survived_unexplained']} unexplained survivors, score {100 * s['score']:.1f} %", flush=True)
            for r in s["survivors"]:
                print(f"  survived: line {r['line']} {r['operator']}: {r['mutant']}", flush=True)
            _write_summary(out / "summary.json", s)
    return 0


if __name__ == "__main__":
    sys.exit(main())
