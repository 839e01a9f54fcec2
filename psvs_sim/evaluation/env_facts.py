"""What a controller needs to know about a Servo env, read in this one place.

The controllers of :mod:`psvs_sim.evaluation.controllers` are built from these facts only,
so that a change of the env (its attributes, its scenario) is adapted here alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ServoEnvFacts:
    obs_mode: str  # "pose" | "features" | "image" | "state"
    action_mode: str  # "twist" | "joint"
    twist_scale: np.ndarray  # (6,) m/s, rad/s of action 1.0 in "twist" mode
    config: object  # the psvs_sim.optics.PSVSConfig the controller believes (the scenario's belief)
    leds_tob: np.ndarray  # (3, 3) LED positions in the TOB frame, LED order
    T_cam_tob_desired: np.ndarray  # (4, 4) the servo goal


def servo_env_facts(env) -> ServoEnvFacts:
    """The facts of a ``psvs_sim/Servo`` env (or any wrapper of one)."""
    base = env.unwrapped
    s = base.session
    return ServoEnvFacts(base.obs_mode, base.action_mode, np.asarray(base.twist_scale, dtype=float), s.belief_config,
                         s.world.target.led_positions(), s.T_cam_tob_desired)
