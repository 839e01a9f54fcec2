"""Evaluation suites: scenario variations along sweep axes, and the seeded episodes they give.

A suite file (schema ``psvs_sim.suite`` v1, every field present, read strictly: a missing,
unknown or ill-typed field is an error naming it by its path, ``suite.sweeps[2].values[0]``):

| field | content |
| --- | --- |
| ``name``, ``description`` | text |
| ``base_scenario`` | a bundled scenario's name or a scenario file (relative to the suite file) |
| ``episodes_per_variation`` | seeded episodes of each variation (``--episodes`` overrides it) |
| ``seed`` | episode ``i`` of every variation has seed ``seed + i`` (the same starts and noise draws for every variation and controller: paired comparisons) |
| ``max_episode_steps`` | the episode's step limit (Servo-v1's ``TimeLimit``) |
| ``sweeps`` | a list of ``{"axis", "values", "scenario"}``: one variation per value of the axis (:data:`AXES`), laid over the base scenario after the sweep's own fixed overrides ``scenario`` (``{}`` for none) |

A sweep's values increase strictly, from the easy end of the axis to the hard end, so that
"where a controller breaks" is the first value whose success rate drops below 90 %.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Callable

from psvs_sim.errors import ConfigError, FileFormatError, PsvsSimError
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.scenario import Scenario, fields as F, load_scenario

SCHEMA = "psvs_sim.suite"
SCHEMA_VERSION = 1
UNITS = {"values": "the unit in the axis name (px, ms, pct, s, mm, deg, mm_s)", "max_episode_steps": "steps"}
#: The occlusion axis hides this LED (the apex) from both views from this time (s) on.
OCCLUDED_LED, OCCLUSION_START_S = 0, 1.0


@dataclass(frozen=True)
class Axis:
    """A sweep axis: what a value means, its bounds, and the scenario fields it sets."""

    description: str
    lo: float
    hi: float
    overrides: Callable[[float], dict]
    needs_random_start: bool = False


def _occlusion(duration_s: float) -> dict:
    window = {"led": OCCLUDED_LED, "view": "both", "start_s": OCCLUSION_START_S,
              "end_s": OCCLUSION_START_S + duration_s}
    return {"disturbances": {"occlusions": [window] if duration_s > 0 else []}}


AXES: dict[str, Axis] = {
    "centroid_sigma_px": Axis("standard deviation of the LED centroid noise (fast sensor)", 0.0, 50.0,
                              lambda v: {"sensor": {"mode": "fast", "noise": True, "centroid_sigma_px": v}}),
    "latency_ms": Axis("frame latency, exposure to the controller", 0.0, 1000.0,
                       lambda v: {"timing": {"latency_s": v / 1e3}}),
    "dropout_pct": Axis("probability that a frame is lost", 0.0, 100.0,
                        lambda v: {"disturbances": {"frame_dropout_probability": v / 100.0}}),
    "occlusion_s": Axis(f"LED {OCCLUDED_LED} (the apex) hidden from both views for this long from "
                        f"t = {OCCLUSION_START_S:g} s", 0.0, 60.0, _occlusion),
    "baseline_error_mm": Axis("believed baseline b minus the true one", -50.0, 50.0,
                              lambda v: {"belief": {"baseline_error_mm": v}}),
    "focal_length_error_pct": Axis("believed focal length f relative to the true one", -50.0, 50.0,
                                   lambda v: {"belief": {"focal_length_error_pct": v}}),
    "hand_eye_translation_error_mm": Axis("believed hand-eye transform displaced along the camera's x axis", -100.0,
                                          100.0, lambda v: {"belief": {"hand_eye_error_mm_deg": [v, 0, 0, 0, 0, 0]}}),
    "hand_eye_rotation_error_deg": Axis("believed hand-eye transform rotated about the camera's x axis", -30.0, 30.0,
                                        lambda v: {"belief": {"hand_eye_error_mm_deg": [0, 0, 0, v, 0, 0]}}),
    "start_translation_mm": Axis("random start: the camera displaced up to this far from its goal per axis", 0.0,
                                 1000.0, lambda v: {"start": {"translation_mm": [v, v, v]}}, needs_random_start=True),
    "start_rotation_deg": Axis("random start: each theta*u component of the camera's rotation from its goal up to "
                               "this", 0.0, 90.0, lambda v: {"start": {"rotation_deg": v}}, needs_random_start=True),
    "target_speed_mm_s": Axis("the TOB moving at constant velocity along the base's x axis", 0.0, 1000.0,
                              lambda v: {"disturbances": {"target_motion": {
                                  "kind": "constant_velocity", "velocity_mm_s": [v, 0.0, 0.0],
                                  "angular_velocity_deg_s": [0.0, 0.0, 0.0]}}}),
}


@dataclass(frozen=True)
class Variation:
    """One value of one sweep: the scenario its episodes run."""

    index: int  # position in the suite (the canonical order)
    axis: str
    value: float
    scenario: Scenario

    @property
    def name(self) -> str:
        return variation_name(self.axis, self.value)


def variation_name(axis: str, value: float) -> str:
    return f"{axis}={value:g}"


@dataclass(frozen=True)
class Suite:
    """A validated suite (module docstring): its record as read, and its variations."""

    name: str
    description: str
    record: dict  # the suite's fields as in the file (written beside a run's results)
    base: Scenario
    episodes_per_variation: int
    seed: int
    max_episode_steps: int
    variations: tuple[Variation, ...]

    @property
    def axes(self) -> list[str]:
        """The suite's axes, each once, in the order of their first sweep."""
        return list(dict.fromkeys(v.axis for v in self.variations))

    def seeds(self, episodes: int | None = None) -> list[int]:
        """The seeds of a variation's episodes (``episodes`` overrides ``episodes_per_variation``)."""
        n = self.episodes_per_variation if episodes is None else episodes
        return [self.seed + i for i in range(n)]


def suite_from_dict(d, where: str = "suite", base_dir: Path | None = None) -> Suite:
    """Validate a suite record (module docstring); every variation's scenario is built and
    checked here, before any episode."""
    d = F.record(d, where, ("name", "description", "base_scenario", "episodes_per_variation", "seed",
                            "max_episode_steps", "sweeps"))
    ref = F.text(d["base_scenario"], f"{where}.base_scenario")
    if base_dir is not None and ref.endswith(".json") and not Path(ref).is_absolute():
        ref = str(base_dir / ref)
    try:
        base = load_scenario(ref)
    except PsvsSimError as exc:
        raise ConfigError(f"{where}.base_scenario: {exc}") from None
    sweeps = d["sweeps"]
    if not isinstance(sweeps, list) or not sweeps:
        raise ConfigError(f"{where}.sweeps must be a non-empty list of sweeps, got {sweeps!r}")
    variations, seen = [], set()
    for i, sweep in enumerate(sweeps):
        w = f"{where}.sweeps[{i}]"
        sweep = F.record(sweep, w, ("axis", "values", "scenario"))
        axis_name = F.choice(sweep["axis"], f"{w}.axis", tuple(AXES))
        axis = AXES[axis_name]
        fixed = sweep["scenario"]
        if not isinstance(fixed, dict):
            raise ConfigError(f"{w}.scenario must be a JSON object of scenario field overrides ({{}} for none), "
                              f"got {fixed!r}")
        try:
            sweep_base = base.replace(**fixed) if fixed else base
        except ConfigError as exc:
            raise ConfigError(f"{w}.scenario: {exc}") from None
        if axis.needs_random_start and sweep_base.start.kind != "random":
            raise ConfigError(f"{w}.axis {axis_name!r} sweeps the random start, but the scenario's start is of kind "
                              f"{sweep_base.start.kind!r}")
        values = sweep["values"]
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{w}.values must be a non-empty list of numbers, got {values!r}")
        values = [F.number(v, f"{w}.values[{k}]", axis.lo, axis.hi) for k, v in enumerate(values)]
        if any(b <= a for a, b in zip(values, values[1:])):
            raise ConfigError(f"{w}.values must increase strictly (from the easy end of the axis), got {values}")
        for k, v in enumerate(values):
            name = variation_name(axis_name, v)
            if name in seen:
                raise ConfigError(f"{w}.values[{k}]: the variation {name!r} is already in the suite")
            seen.add(name)
            try:
                scenario = sweep_base.replace(**axis.overrides(v))
            except ConfigError as exc:
                raise ConfigError(f"{w}.values[{k}] ({name}): {exc}") from None
            variations.append(Variation(len(variations), axis_name, v, scenario))
    return Suite(
        name=F.text(d["name"], f"{where}.name"),
        description=F.text(d["description"], f"{where}.description"),
        record=d,
        base=base,
        episodes_per_variation=F.integer(d["episodes_per_variation"], f"{where}.episodes_per_variation", 1, 100_000),
        seed=F.integer(d["seed"], f"{where}.seed", 0, 2**31 - 1),
        max_episode_steps=F.integer(d["max_episode_steps"], f"{where}.max_episode_steps", 1, 1_000_000),
        variations=tuple(variations),
    )


def bundled_suites() -> list[str]:
    """The names of the suites shipped with the package."""
    root = resources.files("psvs_sim.evaluation") / "suites"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".json"))


def load_suite(ref) -> Suite:
    """A suite from a bundled name (:func:`bundled_suites`) or a suite file; any problem is an
    error naming the file and the field."""
    name = str(ref)
    if name in bundled_suites():
        with resources.as_file(resources.files("psvs_sim.evaluation") / "suites" / f"{name}.json") as path:
            return load_suite(path)
    path = Path(name)
    if not path.is_file():
        raise ConfigError(f"suite {name!r} is neither a bundled suite ({', '.join(bundled_suites())}) nor an "
                          "existing file")
    doc = read_json_document(path, SCHEMA, (SCHEMA_VERSION,))
    try:
        return suite_from_dict(require(doc, "suite", str(path)), "suite", path.parent)
    except ConfigError as exc:
        raise FileFormatError(f"{path}: {exc}") from None


def save_suite(path, record: dict, base: Scenario) -> Path:
    """Write ``record`` as a self-contained suite file: the base scenario is written beside it
    (``<stem>_base_scenario.json``) and the suite names that file, so the run repeats exactly
    even if the bundled scenario changes."""
    path = Path(path)
    base_name = f"{path.stem}_base_scenario.json"
    base.save(path.parent / base_name)
    return write_json_document(path, SCHEMA, SCHEMA_VERSION, UNITS, {"suite": {**record, "base_scenario": base_name}})
