"""The base of the psvs_sim environments: a scenario's session, the action rule, rendering.

Each environment (Servo, Track, Replay) is a task over this base: it says what is observed,
what is rewarded and when an episode ends; the world, the loop, the sensor and the
disturbances come from the scenario (:mod:`psvs_sim.scenario`, :mod:`psvs_sim.sim.session`).
Every environment takes ``scenario=`` (a :class:`~psvs_sim.scenario.Scenario`, a bundled name
or a file) and keyword overrides of the scenario's fields (``robot="puma560"``,
``timing={"latency_s": 0.1}``, ...).
"""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.scenario import Scenario, load_scenario

RENDER_SIZE = (480, 640)


def scenario_of(scenario, overrides: dict, default: str) -> Scenario:
    """The scenario an environment runs: ``scenario`` (default ``default``) with the
    overrides of its fields."""
    fields = set(Scenario.__dataclass_fields__) - {"goal_flange_state_mm_deg", "goal_T_cam_tob_mm_deg"} | {"goal"}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise InvalidInputError(f"unknown argument(s) {unknown}: neither an argument of the environment nor a "
                                f"scenario field ({sorted(fields)})")
    return load_scenario(default if scenario is None else scenario, **overrides)


def check_options(options, allowed: tuple[str, ...], env_name: str) -> dict:
    """``reset``'s options as a dict with only ``allowed`` keys."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise InvalidInputError(f"{env_name}: reset options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InvalidInputError(f"{env_name}: unknown reset options {unknown}; allowed: {list(allowed)}")
    return dict(options)


class OverviewRenderer:
    """The scene's ``overview`` camera (an external view of the arm), rendered on demand."""

    def __init__(self, model):
        self._model, self._renderer = model, None

    def render(self, data) -> np.ndarray:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self._model, *RENDER_SIZE)
        self._renderer.update_scene(data, camera="overview")
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def norm3(v: np.ndarray) -> float:
    """Euclidean norm of a short float vector (``np.linalg.norm``'s result, without its checks)."""
    return math.sqrt(v @ v)


def frame_rate(control_dt: float) -> float:
    """``metadata["render_fps"]``: one rendered frame per step plays the episode in real time."""
    return 1.0 / control_dt


class BaseEnv(gym.Env):
    """Shared pieces of the tasks: metadata per instance and the overview render."""

    # No class-level render_fps: it is the scenario's control rate, which only an instance knows.
    metadata = {"render_modes": ["rgb_array"]}

    def _set_render_fps(self, control_dt: float) -> None:
        self.metadata = {**type(self).metadata, "render_fps": frame_rate(control_dt)}
