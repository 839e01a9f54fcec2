"""``Scenario``: one frozen, validated description of a run (world, task set-up, sensor,
timing, disturbances, and what the controller believes), saved and loaded as JSON.

File: schema ``psvs_sim.scenario`` v2 (a v1 file reads as a PSVS as drawn and believed
as drawn: v2 added the PSVS record's build tolerances and ``belief.psvs_calibration``), written atomically, every field present, units in
the field names (SI inside the PSVS and target records, the paper's mm and degrees in
state vectors ``(x, y, z, thx, thy, thz)``, ``R = Rz(thz) Ry(thy) Rx(thx)``). Reading is
strict: a missing, unknown or ill-typed field is a ``ConfigError`` naming it by its path.

Fields (see the bundled files in ``psvs_sim/scenario/bundled/`` for complete examples):

| field | content |
| --- | --- |
| ``name``, ``description`` | text |
| ``robot`` | ``"puma761"`` or ``"puma560"`` |
| ``psvs`` | the true PSVS: a ``PSVSConfig`` record (SI, with its build tolerances: non-zero ones make it a PSVS as built), or the path of a PSVS config file |
| ``hand_eye`` | ``{"kind": "config"}``: the PSVS record's ``T_flange_cam``; ``{"kind": "aimed", "aim_state_mm_deg"}``: its camera position, tilted so the TOB is at the image centre with the flange at that state (paradigm 1's rule) |
| ``target`` | the LED target (``LedTarget`` fields, m) |
| ``goal`` | ``flange_state_mm_deg`` (where the flange is at the goal) and ``T_cam_tob_mm_deg`` (the TOB in the camera frame there); the TOB is placed so that both hold |
| ``start`` | ``{"kind": "state", "flange_state_mm_deg"}``, ``{"kind": "joints", "q_rad"}``, ``{"kind": "goal"}``, or ``{"kind": "random", "translation_mm", "rotation_deg", "min_manipulability", "view_margin_px", "joint_margin_rad"}`` (the camera displaced from its goal pose, uniform per axis, drawn from the episode's seed) |
| ``timing`` | ``physics_dt_s``, ``camera_rate_hz``, ``latency_s``, ``latency_jitter_s``, ``control_dt_s`` |
| ``sensor`` | ``mode`` (``fast`` / ``image``), ``noise`` (bool), ``centroid_sigma_px`` (fast path), ``observation_image_size_px`` (``null`` or ``[w, h]`` for image observations) |
| ``disturbances`` | ``frame_dropout_probability``; ``occlusions``: a list of ``{"led", "view" (left / right / both), "start_s", "end_s"}``; ``target_motion``: ``{"kind": "none"}``, ``{"kind": "constant_velocity", "velocity_mm_s", "angular_velocity_deg_s"}``, ``{"kind": "random_walk", "sigma_mm_per_sqrt_s"}``, ``{"kind": "path", "file", "speed"}`` or ``{"kind": "operator", "shape"}`` |
| ``belief`` | what perception and the controller are given while the world keeps the truth: the PSVS as drawn (the record without its tolerances: the paper's equations) with the calibration errors ``baseline_error_mm``, ``focal_length_error_pct``, ``principal_point_error_px``, ``hand_eye_error_mm_deg``; or, with ``psvs_calibration`` (null or the path of a ``psvs_sim.psvs_calibration`` file of this PSVS, relative to the scenario's folder), the model that calibration holds, the errors then all zero |
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from psvs_sim.calibration.files import load_psvs_calibration
from psvs_sim.errors import ConfigError, FileFormatError, PsvsSimError
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.geometry import state_to_pose
from psvs_sim.optics.config import PSVSConfig, TOLERANCES
from psvs_sim.perception.two_view import CalibratedPSVS
from psvs_sim.scenario import fields as F
from psvs_sim.scenario.placement import aimed_hand_eye
from psvs_sim.scenario.timing import Timing
from psvs_sim.targets import LedTarget

SCHEMA = "psvs_sim.scenario"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
UNITS = {
    "psvs": "SI (m, rad) as PSVSConfig", "target": "m", "state_mm_deg": "mm, deg (x, y, z, thx, thy, thz)",
    "time": "s", "rate": "Hz", "pixels": "px", "probability": "0..1", "angles": "deg", "q_rad": "rad",
}
ROBOTS = ("puma761", "puma560")
SENSOR_MODES = ("fast", "image")
VIEWS = ("left", "right", "both")
START_KINDS = {
    "state": ("flange_state_mm_deg",),
    "joints": ("q_rad",),
    "goal": (),
    "random": ("translation_mm", "rotation_deg", "min_manipulability", "view_margin_px", "joint_margin_rad"),
}
HAND_EYE_KINDS = {"config": (), "aimed": ("aim_state_mm_deg",)}
MOTION_KINDS = {
    "none": (),
    "constant_velocity": ("velocity_mm_s", "angular_velocity_deg_s"),
    "random_walk": ("sigma_mm_per_sqrt_s",),
    "path": ("file", "speed"),
    "operator": ("shape",),
}
OPERATOR_SHAPES = ("trapezium", "circle", "curve")


@dataclass(frozen=True)
class Start:
    """How an episode starts (see the module table); unused fields are None."""

    kind: str
    flange_state_mm_deg: tuple | None = None
    q_rad: tuple | None = None
    translation_mm: tuple | None = None
    rotation_deg: float | None = None
    min_manipulability: float | None = None
    view_margin_px: float | None = None
    joint_margin_rad: float | None = None

    @classmethod
    def from_dict(cls, d, where: str) -> "Start":
        d = F.kind_record(d, where, START_KINDS)
        kind = d["kind"]
        if kind == "state":
            return cls(kind, flange_state_mm_deg=F.vector(d["flange_state_mm_deg"], f"{where}.flange_state_mm_deg", 6))
        if kind == "joints":
            q = d["q_rad"]
            if not isinstance(q, list) or len(q) != 6:
                raise ConfigError(f"{where}.q_rad must be a list of 6 joint angles (rad), got {q!r}")
            return cls(kind, q_rad=F.vector(q, f"{where}.q_rad", 6))
        if kind == "goal":
            return cls(kind)
        return cls(kind, translation_mm=F.vector(d["translation_mm"], f"{where}.translation_mm", 3, lo=0.0),
                   rotation_deg=F.number(d["rotation_deg"], f"{where}.rotation_deg", 0.0, 90.0),
                   min_manipulability=F.number(d["min_manipulability"], f"{where}.min_manipulability", 0.0),
                   view_margin_px=F.number(d["view_margin_px"], f"{where}.view_margin_px", 0.0),
                   joint_margin_rad=F.number(d["joint_margin_rad"], f"{where}.joint_margin_rad", 0.0))

    def to_dict(self) -> dict:
        return {"kind": self.kind, **{k: _jsonable(getattr(self, k)) for k in START_KINDS[self.kind]}}


@dataclass(frozen=True)
class SensorSpec:
    mode: str = "fast"
    noise: bool = True
    centroid_sigma_px: float = 0.01
    observation_image_size_px: tuple | None = None

    @classmethod
    def from_dict(cls, d, where: str) -> "SensorSpec":
        d = F.record(d, where, ("mode", "noise", "centroid_sigma_px", "observation_image_size_px"))
        size = d["observation_image_size_px"]
        if size is not None:
            size = tuple(F.integer(v, f"{where}.observation_image_size_px[{i}]", 8, 4096)
                         for i, v in enumerate(size)) if isinstance(size, list) and len(size) == 2 else None
            if size is None:
                raise ConfigError(f"{where}.observation_image_size_px must be null or [width, height], "
                                  f"got {d['observation_image_size_px']!r}")
        return cls(F.choice(d["mode"], f"{where}.mode", SENSOR_MODES), F.boolean(d["noise"], f"{where}.noise"),
                   F.number(d["centroid_sigma_px"], f"{where}.centroid_sigma_px", 0.0, 50.0), size)

    def to_dict(self) -> dict:
        return {"mode": self.mode, "noise": self.noise, "centroid_sigma_px": self.centroid_sigma_px,
                "observation_image_size_px": _jsonable(self.observation_image_size_px)}


@dataclass(frozen=True)
class Occlusion:
    """LED ``led`` (0 apex, 1 +y base, 2 -y base) hidden from ``view`` during [start_s, end_s)."""

    led: int
    view: str
    start_s: float
    end_s: float

    @classmethod
    def from_dict(cls, d, where: str) -> "Occlusion":
        d = F.record(d, where, ("led", "view", "start_s", "end_s"))
        start = F.number(d["start_s"], f"{where}.start_s", 0.0)
        end = F.number(d["end_s"], f"{where}.end_s", 0.0)
        if end <= start:
            raise ConfigError(f"{where}.end_s ({end}) must be after start_s ({start})")
        return cls(F.integer(d["led"], f"{where}.led", 0, 2), F.choice(d["view"], f"{where}.view", VIEWS), start, end)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class TargetMotion:
    """How the TOB moves from its goal placement during an episode (see the module table)."""

    kind: str = "none"
    velocity_mm_s: tuple | None = None
    angular_velocity_deg_s: tuple | None = None
    sigma_mm_per_sqrt_s: float | None = None
    file: str | None = None
    speed: float | None = None
    shape: str | None = None

    @classmethod
    def from_dict(cls, d, where: str) -> "TargetMotion":
        d = F.kind_record(d, where, MOTION_KINDS)
        kind = d["kind"]
        if kind == "none":
            return cls()
        if kind == "constant_velocity":
            return cls(kind, velocity_mm_s=F.vector(d["velocity_mm_s"], f"{where}.velocity_mm_s", 3),
                       angular_velocity_deg_s=F.vector(d["angular_velocity_deg_s"], f"{where}.angular_velocity_deg_s", 3))
        if kind == "random_walk":
            return cls(kind, sigma_mm_per_sqrt_s=F.number(d["sigma_mm_per_sqrt_s"], f"{where}.sigma_mm_per_sqrt_s", 0.0))
        if kind == "path":
            return cls(kind, file=F.text(d["file"], f"{where}.file"),
                       speed=F.number(d["speed"], f"{where}.speed", 0.0, 10.0, strict_lo=True))
        return cls(kind, shape=F.choice(d["shape"], f"{where}.shape", OPERATOR_SHAPES))

    def to_dict(self) -> dict:
        return {"kind": self.kind, **{k: _jsonable(getattr(self, k)) for k in MOTION_KINDS[self.kind]}}


@dataclass(frozen=True)
class Disturbances:
    frame_dropout_probability: float = 0.0
    occlusions: tuple = ()
    target_motion: TargetMotion = TargetMotion()

    @classmethod
    def from_dict(cls, d, where: str) -> "Disturbances":
        d = F.record(d, where, ("frame_dropout_probability", "occlusions", "target_motion"))
        occ = d["occlusions"]
        if not isinstance(occ, list):
            raise ConfigError(f"{where}.occlusions must be a list, got {occ!r}")
        return cls(F.number(d["frame_dropout_probability"], f"{where}.frame_dropout_probability", 0.0, 1.0),
                   tuple(Occlusion.from_dict(o, f"{where}.occlusions[{i}]") for i, o in enumerate(occ)),
                   TargetMotion.from_dict(d["target_motion"], f"{where}.target_motion"))

    def to_dict(self) -> dict:
        return {"frame_dropout_probability": self.frame_dropout_probability,
                "occlusions": [o.to_dict() for o in self.occlusions], "target_motion": self.target_motion.to_dict()}


@dataclass(frozen=True)
class Belief:
    """Calibration errors (what perception and the controller are told, minus the drawing),
    or the calibration file whose model they are given (``psvs_calibration``, an absolute
    path once read: :meth:`Scenario.from_dict` resolves it)."""

    baseline_error_mm: float = 0.0
    focal_length_error_pct: float = 0.0
    principal_point_error_px: tuple = (0.0, 0.0)
    hand_eye_error_mm_deg: tuple = (0.0,) * 6
    psvs_calibration: str | None = None

    @classmethod
    def from_dict(cls, d, where: str, base_dir: Path | None = None) -> "Belief":
        d = F.record(d, where, ("baseline_error_mm", "focal_length_error_pct", "principal_point_error_px",
                                "hand_eye_error_mm_deg", "psvs_calibration"))
        path = d["psvs_calibration"]
        if path is not None:
            path = Path(F.text(path, f"{where}.psvs_calibration"))
            path = str(path if path.is_absolute() or base_dir is None else (base_dir / path).resolve())
        b = cls(F.number(d["baseline_error_mm"], f"{where}.baseline_error_mm", -50.0, 50.0),
                F.number(d["focal_length_error_pct"], f"{where}.focal_length_error_pct", -50.0, 50.0),
                F.vector(d["principal_point_error_px"], f"{where}.principal_point_error_px", 2),
                F.vector(d["hand_eye_error_mm_deg"], f"{where}.hand_eye_error_mm_deg", 6), path)
        errors = [k for k, v in dataclasses.asdict(b).items() if k != "psvs_calibration" and v != getattr(cls(), k)]
        if path is not None and errors:
            raise ConfigError(f"{where}.psvs_calibration gives the model perception believes: {where}.{errors[0]} "
                              f"must then be zero (a calibration's errors are in its file), got {getattr(b, errors[0])}")
        return b

    def to_dict(self) -> dict:
        return {k: _jsonable(v) for k, v in dataclasses.asdict(self).items()}

    @property
    def is_exact(self) -> bool:
        return self == Belief()


@dataclass(frozen=True, eq=False)
class Scenario:
    """One run's world, set-up, sensor, timing, disturbances and belief (module docstring)."""

    name: str
    description: str
    robot: str
    psvs: PSVSConfig
    hand_eye: dict
    target: LedTarget
    goal_flange_state_mm_deg: tuple
    goal_T_cam_tob_mm_deg: tuple
    start: Start
    timing: Timing
    sensor: SensorSpec
    disturbances: Disturbances
    belief: Belief

    # ------------------------------------------------------------------ files
    @classmethod
    def from_dict(cls, d, where: str = "scenario", base_dir: Path | None = None) -> "Scenario":
        d = F.record(d, where, ("name", "description", "robot", "psvs", "hand_eye", "target", "goal", "start",
                                "timing", "sensor", "disturbances", "belief"))
        goal = F.record(d["goal"], f"{where}.goal", ("flange_state_mm_deg", "T_cam_tob_mm_deg"))
        hand_eye = F.kind_record(d["hand_eye"], f"{where}.hand_eye", HAND_EYE_KINDS)
        if hand_eye["kind"] == "aimed":
            hand_eye = {"kind": "aimed",
                        "aim_state_mm_deg": F.vector(hand_eye["aim_state_mm_deg"], f"{where}.hand_eye.aim_state_mm_deg", 6)}
        t = F.record(d["timing"], f"{where}.timing", ("physics_dt_s", "camera_rate_hz", "latency_s", "latency_jitter_s",
                                                      "control_dt_s"))
        try:
            timing = Timing.from_dict({k: F.number(v, f"{where}.timing.{k}", 0.0) for k, v in t.items()})
        except PsvsSimError as exc:
            raise ConfigError(f"{where}.timing: {exc}") from None
        target = F.record(d["target"], f"{where}.target", tuple(LedTarget.__dataclass_fields__))
        try:
            target = LedTarget(**{k: F.number(v, f"{where}.target.{k}") for k, v in target.items()})
        except PsvsSimError as exc:
            raise ConfigError(f"{where}.target: {exc}") from None
        return cls(
            name=F.text(d["name"], f"{where}.name"),
            description=F.text(d["description"], f"{where}.description"),
            robot=F.choice(d["robot"], f"{where}.robot", ROBOTS),
            psvs=_psvs(d["psvs"], f"{where}.psvs", base_dir),
            hand_eye=hand_eye,
            target=target,
            goal_flange_state_mm_deg=F.vector(goal["flange_state_mm_deg"], f"{where}.goal.flange_state_mm_deg", 6),
            goal_T_cam_tob_mm_deg=F.vector(goal["T_cam_tob_mm_deg"], f"{where}.goal.T_cam_tob_mm_deg", 6),
            start=Start.from_dict(d["start"], f"{where}.start"),
            timing=timing,
            sensor=SensorSpec.from_dict(d["sensor"], f"{where}.sensor"),
            disturbances=Disturbances.from_dict(d["disturbances"], f"{where}.disturbances"),
            belief=Belief.from_dict(d["belief"], f"{where}.belief", base_dir),
        )._checked_belief(where)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "robot": self.robot,
            "psvs": self.psvs.to_dict(),
            "hand_eye": {k: _jsonable(v) for k, v in self.hand_eye.items()},
            "target": self.target.to_dict(),
            "goal": {"flange_state_mm_deg": list(self.goal_flange_state_mm_deg),
                     "T_cam_tob_mm_deg": list(self.goal_T_cam_tob_mm_deg)},
            "start": self.start.to_dict(),
            "timing": self.timing.to_dict(),
            "sensor": self.sensor.to_dict(),
            "disturbances": self.disturbances.to_dict(),
            "belief": self.belief.to_dict(),
        }

    def save(self, path) -> Path:
        """Write the scenario (schema psvs_sim.scenario, the current version), atomically."""
        return write_json_document(path, SCHEMA, SCHEMA_VERSION, UNITS, {"scenario": self.to_dict()})

    @classmethod
    def load(cls, path) -> "Scenario":
        """Read a scenario file; any problem is a ``FileFormatError`` naming the file and the field."""
        doc = read_json_document(path, SCHEMA, READABLE_VERSIONS)
        record = require(doc, "scenario", str(path))
        if doc["schema_version"] == 1 and isinstance(record, dict):
            record = _from_v1(record)
        try:
            return cls.from_dict(record, "scenario", Path(path).parent)
        except ConfigError as exc:
            raise FileFormatError(f"{path}: {exc}") from None

    def replace(self, **changes) -> "Scenario":
        """A validated copy with fields changed; nested records merge (``timing={"latency_s": 0.1}``
        changes that one field), a record of another ``kind`` replaces the old one whole."""
        return Scenario.from_dict(F.merge(self.to_dict(), changes, "scenario"), "scenario")

    def __eq__(self, other) -> bool:
        return isinstance(other, Scenario) and self.to_dict() == other.to_dict()

    __hash__ = None

    # ------------------------------------------------------------------ derived
    @property
    def T_cam_tob_desired(self) -> np.ndarray:
        return state_to_pose(self.goal_T_cam_tob_mm_deg)

    @property
    def T_world_flange_goal(self) -> np.ndarray:
        return state_to_pose(self.goal_flange_state_mm_deg)

    def true_config(self) -> PSVSConfig:
        """The PSVS as built and mounted: the world renders with it."""
        if self.hand_eye["kind"] == "config":
            return self.psvs
        T = aimed_hand_eye(self.psvs.T_flange_cam, state_to_pose(self.hand_eye["aim_state_mm_deg"]),
                           self.T_world_flange_goal, self.T_cam_tob_desired)
        return self.psvs.replace(T_flange_cam=T)

    def belief_config(self, true: PSVSConfig | None = None):
        """The PSVS model that perception and the controller are given: the truth as drawn
        (``nominal()``: the record itself when it has no tolerances) plus the belief's
        errors, or the model of ``belief.psvs_calibration`` (a ``PSVSConfig`` or a
        ``CalibratedPSVS``) mounted as the truth is."""
        true = self.true_config() if true is None else true
        b = self.belief
        if b.psvs_calibration is not None:
            return self._calibrated_belief(true)
        drawn = true.nominal()
        if b.is_exact:
            return drawn
        cx, cy = drawn.principal_point
        err = b.hand_eye_error_mm_deg
        return drawn.replace(
            baseline_m=true.baseline_m + b.baseline_error_mm / 1e3,
            focal_length_m=true.focal_length_m * (1.0 + b.focal_length_error_pct / 100.0),
            principal_point_px=(cx + b.principal_point_error_px[0], cy + b.principal_point_error_px[1]),
            T_flange_cam=drawn.T_flange_cam @ state_to_pose(err),
        )

    def _calibrated_belief(self, true: PSVSConfig):
        """The calibration file's model. Its hand-eye transform was calibrated with the PSVS
        mounted as the record says; an aimed mounting turns the camera on the flange, and the
        calibrated camera frame turns with it."""
        model = load_psvs_calibration(self.belief.psvs_calibration, expect=self.psvs)
        T = true.T_flange_cam @ np.linalg.inv(self.psvs.T_flange_cam) @ model.T_flange_cam
        if isinstance(model, CalibratedPSVS):
            return dataclasses.replace(model, design=model.design.replace(T_flange_cam=T))
        return model.replace(T_flange_cam=T)

    def _checked_belief(self, where: str) -> "Scenario":
        """The scenario, once its calibration file (if any) is read and found to be of its PSVS."""
        if self.belief.psvs_calibration is not None:
            try:
                self._calibrated_belief(self.psvs)
            except PsvsSimError as exc:
                raise ConfigError(f"{where}.belief.psvs_calibration: {exc}") from None
        return self

    def T_world_tob(self, true: PSVSConfig | None = None) -> np.ndarray:
        """Where the TOB stands: seen at ``goal.T_cam_tob`` with the flange at the goal state."""
        true = self.true_config() if true is None else true
        return self.T_world_flange_goal @ true.T_flange_cam @ self.T_cam_tob_desired


def _psvs(value, where: str, base_dir: Path | None) -> PSVSConfig:
    if isinstance(value, str):
        path = Path(value)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        try:
            return PSVSConfig.load(path)
        except PsvsSimError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    if not isinstance(value, dict):
        raise ConfigError(f"{where} must be a PSVS configuration record or the path of a PSVS config file, "
                          f"got {type(value).__name__}")
    missing = [f.name for f in dataclasses.fields(PSVSConfig) if f.name not in value]
    if missing:
        raise ConfigError(f"{where} is missing the field(s) {missing}")
    try:
        cfg = PSVSConfig.from_dict(value)
    except (PsvsSimError, TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return cfg


def _from_v1(record: dict) -> dict:
    """A v1 scenario record as v2: its PSVS record as drawn, its belief without a calibration file."""
    out = dict(record)
    if isinstance(out.get("psvs"), dict):
        out["psvs"] = {**_jsonable(TOLERANCES), **out["psvs"]}
    if isinstance(out.get("belief"), dict):
        out["belief"] = {"psvs_calibration": None, **out["belief"]}
    return out


def _jsonable(v):
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v
