"""Controllers under test: the ``Controller`` protocol, one adapter over its two forms, the
per-step guard, and the specs that name them (``psvs-sim evaluate --controller SPEC``).

A controller maps one observation of the Servo env to one action. It comes in either form:

* a callable ``obs -> action`` (a function, or an object with ``__call__``: the built-in
  policies are of this form), or
* an object with ``act(obs) -> action`` and, optionally, ``reset(info)``, called with the
  ``info`` dict of ``env.reset`` at the start of every episode (:class:`Controller`).

It may declare the observation it needs as ``obs_mode`` (``"pose"``, the default,
``"features"``, ``"image"`` or ``"state"``) and the action it gives as ``action_mode``
(``"twist"``, the default, or ``"joint"``): class or instance attributes.

Specs (:func:`parse_controller_spec`):

| spec | controller | needs |
| --- | --- | --- |
| ``pbvs[:gain=G]`` | ViSP's PBVS, constant gain (default 1.0) | ``pose`` |
| ``pbvs-adaptive[:gain_at_0=,gain_at_inf=,slope_at_0=]`` | PBVS with ViSP's ``vpAdaptiveGain`` (defaults 2.5, 0.8, 10: ``ADAPTIVE_DEFAULTS``) | ``pose`` |
| ``ibvs[:gain=G,interaction=current\\|desired\\|mean]`` | IBVS on the six LED image points (defaults 1.0, current) | ``features`` |
| ``module:attr[:key=value,...]`` | a user's controller: an object of either form, or a class (built per env by its ``for_env(env, **params)``, else ``cls(**params)``; the parameters are the keyword parameters with a number or bool default) | its ``obs_mode`` |
| ``sb3:PATH.zip[:algo=PPO,obs_mode=pose,action_mode=twist,deterministic=true]`` | a saved Stable-Baselines3 model (``pip install -e ".[rl]"``); a ``policy.json`` beside it (``psvs-sim train``'s, :mod:`psvs_sim.training.record`) gives the algorithm, the modes, the observation scaling and the residual PBVS | ``obs_mode`` |
| ``tcp://HOST:PORT`` | a controller in another process, a ``psvs_sim.remote`` client (``psvs-sim evaluate`` listens on HOST:PORT, port 0: a free one, printed; :mod:`psvs_sim.evaluation.ports`) | ``pose`` (the messages carry every observation), ``twist`` |

Parameters are typed ``key=value`` pairs separated by commas; an unknown key or a bad value
is an ``InvalidInputError`` naming the controller and the key. A ``module:attr`` whose module
does not import, lacks the attribute or holds no controller is a :class:`ControllerImportError`
(an ``InvalidInputError``): ``psvs-sim evaluate`` records that controller's episodes with it
(:func:`unavailable_spec`) and runs the others. A spec is a small frozen value (picklable:
worker processes rebuild the controller from it).

A new kind of spec is one entry in :data:`_SCHEMES` (a prefix ``scheme:`` and its parser) and
one in :data:`_BUILDERS` (how its controller is built for an env).

Every step of a built controller is guarded: an exception, an action of the wrong shape or
one with a NaN/inf is a :class:`psvs_sim.errors.ControllerError` with a ``reason``, never a
crash of the run.
"""

from __future__ import annotations

import importlib
import inspect
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from psvs_sim.control.ibvs import INTERACTIONS
from psvs_sim.control.pbvs import AdaptiveGain
from psvs_sim.control.policy import IBVSPolicy, PBVSPolicy
from psvs_sim.errors import ControllerError, FileFormatError, InvalidInputError
from psvs_sim.extras import import_extra
from psvs_sim.evaluation.env_facts import servo_env_facts
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.remote import parse_address
from psvs_sim.sim.servo import DEFAULT_GAIN
from psvs_sim.training.record import PolicyRecord, TrainedPolicy, load_record, record_path

OBS_MODES = ("pose", "features", "image", "state")
ACTION_MODES = ("twist", "joint")
ACTION_SHAPE = (6,)
SB3_ALGORITHMS = ("A2C", "DDPG", "DQN", "PPO", "SAC", "TD3")
#: ``pbvs-adaptive``'s (gain_at_0, gain_at_inf, slope_at_0). ViSP's example values (4, 0.4,
#: 30) make the jerk-limited PUMA 761 oscillate about the goal (9 of Servo-v1's seeds 0-19
#: succeed); with these, 30 of seeds 0-29 succeed in a median of 118 steps (constant gain 1:
#: 173) and the paper's start converges in 193 steps (gain 1: 257).
ADAPTIVE_DEFAULTS = (2.5, 0.8, 10.0)


@runtime_checkable
class Controller(Protocol):
    """A controller object: ``reset(info)`` at the start of each episode, ``act(obs)`` each step.

    ``act`` returns the env's action, a (6,) array in [-1, 1] (values outside are clipped
    by the env). A plain callable ``obs -> action`` is the other accepted form.
    """

    def reset(self, info: dict) -> None: ...

    def act(self, obs) -> np.ndarray: ...


class ControllerImportError(InvalidInputError):
    """A ``module:attr`` controller cannot be had: the module does not import, has no such
    attribute, or the attribute is no controller."""


class GuardedController:
    """One interface over both forms of a controller, with every call guarded.

    ``reset(info)`` and ``act(obs)`` raise :class:`ControllerError` (naming the controller
    ``name``) when the controller raises, or its action is not a finite array of
    ``action_shape``; ``KeyboardInterrupt`` and ``SystemExit`` pass through.
    """

    def __init__(self, controller, name: str, action_shape: tuple[int, ...] = ACTION_SHAPE):
        act = getattr(controller, "act", None)
        if callable(act):
            reset = getattr(controller, "reset", None)
            if reset is not None and not callable(reset):
                raise InvalidInputError(f"controller {name!r}: its 'reset' attribute is not callable")
        elif callable(controller):
            act, reset = controller, None
        else:
            raise InvalidInputError(f"controller {name!r} ({type(controller).__name__}) is neither a callable "
                                    "obs -> action nor an object with act(obs) and reset(info)")
        self.controller, self.name, self.action_shape = controller, name, tuple(action_shape)
        self._act, self._reset = act, reset

    def reset(self, info: dict) -> None:
        if self._reset is not None:
            try:
                self._reset(info)
            except Exception as exc:
                raise ControllerError("controller_raised",
                                      f"controller {self.name!r} raised in reset: {type(exc).__name__}: {exc}") from exc

    def act(self, obs) -> np.ndarray:
        try:
            action = self._act(obs)
        except Exception as exc:
            raise ControllerError("controller_raised",
                                  f"controller {self.name!r} raised: {type(exc).__name__}: {exc}") from exc
        try:
            a = np.array(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ControllerError("controller_bad_shape", f"controller {self.name!r} returned a "
                                  f"{type(action).__name__}, not a numeric action of shape {self.action_shape}") from None
        if a.shape != self.action_shape:
            raise ControllerError("controller_bad_shape", f"controller {self.name!r} returned an action of shape "
                                  f"{a.shape}, expected {self.action_shape}")
        if not np.isfinite(a).all():
            raise ControllerError("controller_nonfinite",
                                  f"controller {self.name!r} returned a non-finite action {a.tolist()}")
        return a


# ---------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class _Param:
    name: str
    kind: str  # "positive" | "nonnegative" | "real" | "integer" | "choice" | "bool"
    default: Any
    choices: tuple[str, ...] = ()

    def parse(self, controller: str, text: str):
        bad = f"controller {controller!r}: {self.name}="
        if self.kind in ("positive", "nonnegative", "real"):
            try:
                x = float(text)
            except ValueError:
                raise InvalidInputError(f"{bad}{text!r} is not a number") from None
            if self.kind == "real":
                if not math.isfinite(x):
                    raise InvalidInputError(f"{bad}{text} must be finite")
                return x
            if not math.isfinite(x) or x < 0 or (x == 0 and self.kind == "positive"):
                raise InvalidInputError(f"{bad}{text} must be {'>' if self.kind == 'positive' else '>='} 0 and finite")
            return x
        if self.kind == "integer":
            try:
                return int(text)
            except ValueError:
                raise InvalidInputError(f"{bad}{text!r} is not an integer") from None
        if self.kind == "bool":
            if text.lower() not in ("true", "false", "1", "0"):
                raise InvalidInputError(f"{bad}{text!r} must be true or false")
            return text.lower() in ("true", "1")
        if text not in self.choices:
            raise InvalidInputError(f"{bad}{text!r} must be one of {list(self.choices)}")
        return text


@dataclass(frozen=True)
class _Kind:
    obs_mode: str
    params: tuple[_Param, ...]


_KINDS = {
    "pbvs": _Kind("pose", (_Param("gain", "positive", DEFAULT_GAIN),)),
    "pbvs-adaptive": _Kind("pose", (_Param("gain_at_0", "positive", ADAPTIVE_DEFAULTS[0]),
                                    _Param("gain_at_inf", "positive", ADAPTIVE_DEFAULTS[1]),
                                    _Param("slope_at_0", "nonnegative", ADAPTIVE_DEFAULTS[2]))),
    "ibvs": _Kind("features", (_Param("gain", "positive", 1.0),
                               _Param("interaction", "choice", "current", INTERACTIONS))),
    "sb3": _Kind("pose", (_Param("algo", "choice", "PPO", SB3_ALGORITHMS),
                          _Param("obs_mode", "choice", "pose", OBS_MODES),
                          _Param("action_mode", "choice", "twist", ACTION_MODES),
                          _Param("deterministic", "bool", True))),
}
_BUILTIN = ("pbvs", "pbvs-adaptive", "ibvs")
_DOTTED = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")


def _parse_params(controller: str, kind: _Kind, text: str) -> dict:
    values = {p.name: p.default for p in kind.params}
    by_name = {p.name: p for p in kind.params}
    seen = set()
    for item in text.split(",") if text else ():
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise InvalidInputError(f"controller {controller!r}: parameter {item!r} is not key=value")
        if key not in by_name:
            raise InvalidInputError(f"controller {controller!r}: unknown parameter {key!r}; known: {sorted(by_name)}")
        if key in seen:
            raise InvalidInputError(f"controller {controller!r}: parameter {key!r} given twice")
        seen.add(key)
        values[key] = by_name[key].parse(controller, value.strip())
    return values


# ---------------------------------------------------------------------- specs
@dataclass(frozen=True)
class ControllerSpec:
    """A parsed controller spec: call ``build(env)`` for a :class:`GuardedController`.

    ``kind``: ``pbvs``, ``pbvs-adaptive``, ``ibvs``, ``module``, ``sb3``, ``tcp`` (a key of
    :data:`_BUILDERS`) or ``unavailable`` (:func:`unavailable_spec`); ``target``: the
    ``module:attr``, the model path, the address or the problem of an unavailable one; ``params``: the
    typed parameters (defaults filled in); ``obs_mode`` / ``action_mode``: what the
    controller needs of the env.
    """

    text: str
    kind: str
    obs_mode: str
    action_mode: str
    params: tuple[tuple[str, Any], ...] = ()
    target: str = ""

    @property
    def name(self) -> str:
        return self.text

    def build(self, env) -> GuardedController:
        """The controller for ``env`` (a Servo env or a wrapper of one) whose observation and
        action modes must be this spec's."""
        facts = servo_env_facts(env)
        for what, need, have in (("obs_mode", self.obs_mode, facts.obs_mode),
                                 ("action_mode", self.action_mode, facts.action_mode)):
            if need != have:
                raise InvalidInputError(f"controller {self.name!r} needs {what}={need!r}, the env has {have!r}")
        return GuardedController(_BUILDERS[self.kind](self, env, facts, dict(self.params)), self.name)

    __call__ = build


def _build_module(spec: ControllerSpec, env, facts, p: dict):
    obj = _import_target(spec.target)
    if isinstance(obj, type):
        return obj.for_env(env, **p) if callable(getattr(obj, "for_env", None)) else obj(**p)
    return obj


def _build_unavailable(spec: ControllerSpec, env, facts, p: dict):
    raise ControllerImportError(spec.target)


def _build_tcp(spec: ControllerSpec, env, facts, p: dict):
    raise InvalidInputError(f"controller {spec.name!r} runs in another process: it is played through its port "
                            "by psvs-sim evaluate (psvs_sim.evaluation.ports), not built here")


def _build_ibvs(spec: ControllerSpec, env, facts, p: dict):
    if not isinstance(facts.config, PSVSConfig):  # IBVS's interaction matrix lives in the drawing's views
        raise InvalidInputError(f"controller {spec.name!r} (IBVS) needs the PSVS as drawn, the scenario's "
                                "belief.psvs_calibration holds a general calibrated model: use a PBVS controller")
    return IBVSPolicy(facts.config, facts.leds_tob, facts.T_cam_tob_desired, p["gain"], p["interaction"],
                      facts.twist_scale)


def _build_sb3(spec: ControllerSpec, env, facts, p: dict) -> TrainedPolicy:
    """A saved Stable-Baselines3 model as a callable ``obs -> action``, with the scaling and
    the residual PBVS of its ``policy.json`` when it has one."""
    model = _sb3_algorithm(spec.name, p["algo"]).load(spec.target, device="cpu")
    shape, obs_shape = tuple(model.observation_space.shape), tuple(env.observation_space.shape)
    if shape != obs_shape:
        raise InvalidInputError(f"controller {spec.name!r}: the model observes shape {shape}, the env gives {obs_shape}")
    record = _sb3_record(spec.name, spec.target)
    gain = None if record is None else record.residual_pbvs_gain
    return TrainedPolicy(model, record, None if gain is None else PBVSPolicy(gain, facts.twist_scale),
                         p["deterministic"])


_BUILDERS = {
    "pbvs": lambda spec, env, facts, p: PBVSPolicy(p["gain"], facts.twist_scale),
    "pbvs-adaptive": lambda spec, env, facts, p: PBVSPolicy(_adaptive_gain(spec.name, p), facts.twist_scale),
    "ibvs": _build_ibvs,
    "module": _build_module,
    "sb3": _build_sb3,
    "tcp": _build_tcp,
    "unavailable": _build_unavailable,
}


@dataclass(frozen=True)
class Parameter:
    """A parameter a controller spec can set: ``kind`` ``positive`` | ``nonnegative`` |
    ``real`` | ``integer`` | ``choice`` | ``bool``, with its ``choices`` and ``default``."""

    name: str
    kind: str
    default: Any
    choices: tuple[str, ...] = ()


def controller_parameters(spec: ControllerSpec) -> dict[str, Parameter]:
    """The parameters of a built-in or ``module:attr`` controller (a class's), by name; an
    SB3 model, a remote controller or an object has none."""
    if spec.kind in _BUILTIN:
        params = _KINDS[spec.kind].params
    elif spec.kind == "module":
        obj = _import_target(spec.target)
        params = _module_params(obj) if isinstance(obj, type) else ()
    else:
        params = ()
    return {p.name: Parameter(p.name, p.kind, p.default, p.choices) for p in params}


def with_parameters(spec: ControllerSpec, values: dict) -> ControllerSpec:
    """``spec`` with ``values`` (name -> value, each one of :func:`controller_parameters`)
    set, the spec's other parameters kept; parsed again, so every value is checked."""
    known = controller_parameters(spec)
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise InvalidInputError(f"controller {spec.text!r} has no parameter {unknown[0]!r}; known: {sorted(known)}")
    params = {**dict(spec.params), **values}
    text = ",".join(f"{k}={_spec_value(v)}" for k, v in params.items())
    head = spec.kind if spec.kind in _BUILTIN else spec.target
    return parse_controller_spec(f"{head}:{text}" if text else head)


def _spec_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(float(v)) if isinstance(v, float) else str(v)


def unavailable_spec(text: str, problem: ControllerImportError) -> ControllerSpec:
    """The spec of a controller that cannot be had (``problem``): an evaluation records each
    of its episodes as ``controller_import_failed`` with the message, without an env."""
    return ControllerSpec(text.strip(), "unavailable", "pose", "twist", target=str(problem))


def _adaptive_gain(name: str, p: dict) -> AdaptiveGain:
    if not p["gain_at_0"] > p["gain_at_inf"]:
        raise InvalidInputError(f"controller {name!r}: gain_at_0 ({p['gain_at_0']}) must exceed "
                                f"gain_at_inf ({p['gain_at_inf']})")
    return AdaptiveGain(p["gain_at_0"], p["gain_at_inf"], p["slope_at_0"])


def parse_controller_spec(spec: str) -> ControllerSpec:
    """Parse ``spec`` (module docstring), checking everything that can be checked before an
    env exists: the kind, the parameters and their values, that a ``module:attr`` imports
    and is a controller (else :class:`ControllerImportError`), that an SB3 model file exists
    and Stable-Baselines3 is installed."""
    if not isinstance(spec, str) or not spec.strip():
        raise InvalidInputError(f"a controller spec must be a non-empty string, got {spec!r}")
    text = spec.strip()
    head, _, rest = text.partition(":")
    if head in _BUILTIN:
        kind = _KINDS[head]
        params = _parse_params(head, kind, rest)
        if head == "pbvs-adaptive":
            _adaptive_gain(text, params)
        return ControllerSpec(text, head, kind.obs_mode, "twist", tuple(params.items()))
    if head in _SCHEMES:
        return _SCHEMES[head](text, rest)
    attr, _, params = rest.partition(":")
    if attr and _DOTTED.fullmatch(head) and _DOTTED.fullmatch(attr):
        return _parse_module(text, f"{head}:{attr}", params)
    raise InvalidInputError(f"unknown controller spec {text!r}: use {', '.join(_BUILTIN)} (with :key=value,... "
                            f"parameters), module:attr or {', '.join(f'{k}:...' for k in _SCHEMES)}")


def _parse_module(text: str, target: str, params_text: str) -> ControllerSpec:
    obj = _import_target(target)
    obs_mode, action_mode = (getattr(obj, a, d) for a, d in (("obs_mode", "pose"), ("action_mode", "twist")))
    if obs_mode not in OBS_MODES or action_mode not in ACTION_MODES:
        raise InvalidInputError(f"controller {text!r} declares obs_mode={obs_mode!r}, action_mode={action_mode!r}; "
                                f"use one of {list(OBS_MODES)} and {list(ACTION_MODES)}")
    if not isinstance(obj, type):
        if params_text:
            raise InvalidInputError(f"controller {text!r}: {target} is an object, not a class: it takes no parameters")
        try:
            GuardedController(obj, text)  # the form check, before any episode
        except InvalidInputError as exc:
            raise ControllerImportError(str(exc)) from None
    params = _parse_params(text, _Kind(obs_mode, _module_params(obj)), params_text) if params_text else {}
    return ControllerSpec(text, "module", obs_mode, action_mode, tuple(params.items()), target)


def _module_params(cls: type) -> tuple[_Param, ...]:
    """A user's controller class's parameters: the keyword parameters of its ``for_env``
    (after ``env``) or of its constructor, typed by their defaults (a number: a number,
    an int: an integer, ``True``/``False``: a bool); one without a default or of another
    type cannot be set from a spec."""
    make = getattr(cls, "for_env", None)
    signature = inspect.signature(make if callable(make) else cls)
    names = list(signature.parameters)[1 if callable(make) else 0:]
    params = []
    for name in names:
        p = signature.parameters[name]
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.POSITIONAL_ONLY):
            continue
        if isinstance(p.default, bool):
            params.append(_Param(name, "bool", p.default))
        elif isinstance(p.default, int):
            params.append(_Param(name, "integer", p.default))
        elif isinstance(p.default, float):
            params.append(_Param(name, "real", p.default))
    return tuple(params)


def _import_target(target: str):
    module_name, _, attr = target.partition(":")
    try:
        obj = importlib.import_module(module_name)
    except Exception as exc:  # the user's module may fail in any way while importing
        raise ControllerImportError(f"controller {target!r}: module {module_name!r} does not import: "
                                f"{type(exc).__name__}: {exc}") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ControllerImportError(f"controller {target!r}: {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not (isinstance(obj, type) or callable(obj) or callable(getattr(obj, "act", None))):
        raise ControllerImportError(f"controller {target!r} ({type(obj).__name__}) is neither a callable "
                                    "obs -> action, an object with act(obs), nor a class of either")
    return obj


def _parse_sb3(text: str, rest: str) -> ControllerSpec:
    path, sep, tail = rest.rpartition(":")
    if not sep or "=" not in tail:  # no parameters: the whole rest is the path
        path, tail = rest, ""
    if not path.endswith(".zip"):
        raise InvalidInputError(f"controller {text!r}: an SB3 model must be a saved .zip file, got {path!r}")
    if not Path(path).is_file():
        raise InvalidInputError(f"controller {text!r}: no SB3 model file at {path!r}")
    record = _sb3_record(text, path)
    params = _parse_params(text, _KINDS["sb3"], tail)
    if record is not None:  # the record's modes, unless the spec names them (then they must agree)
        given = {item.partition("=")[0].strip() for item in tail.split(",") if item}
        for key, value in (("algo", record.algo), ("obs_mode", record.obs_mode), ("action_mode", record.action_mode)):
            if key in given and params[key] != value:
                raise InvalidInputError(f"controller {text!r}: {key}={params[key]} but the model's "
                                        f"{record_path(path)} says {value}")
            params[key] = value
    _sb3_algorithm(text, params["algo"])
    return ControllerSpec(text, "sb3", params["obs_mode"], params["action_mode"], tuple(params.items()), path)


def _sb3_record(text: str, path: str) -> PolicyRecord | None:
    """The model's ``policy.json`` (:mod:`psvs_sim.training.record`), if it has one."""
    where = record_path(path)
    if not where.exists():
        return None
    try:
        return load_record(where)
    except FileFormatError as exc:
        raise InvalidInputError(f"controller {text!r}: {exc}") from None


def _parse_tcp(text: str, rest: str) -> ControllerSpec:
    if not rest.startswith("//"):
        raise InvalidInputError(f"controller {text!r}: a remote controller is tcp://HOST:PORT")
    try:
        host, port = parse_address(text, listening=True)
    except InvalidInputError as exc:
        raise InvalidInputError(f"controller {text!r}: {exc}") from None
    return ControllerSpec(text, "tcp", "pose", "twist", (("host", host), ("port", port)), text)


#: ``scheme:`` prefix -> its parser ``(text, rest after the colon) -> ControllerSpec``.
_SCHEMES = {"sb3": _parse_sb3, "tcp": _parse_tcp}


def _sb3_algorithm(name: str, algo: str):
    return getattr(import_extra("stable_baselines3", f"controller {name!r}", "Stable-Baselines3", "rl"), algo)
