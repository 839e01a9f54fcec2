"""The visual-servo laws as policies for ``psvs_sim/Servo-v1`` (the baselines).

* ``PBVSPolicy``: ``action = policy(obs)`` with a ``"pose"`` observation: the twist
  ``v = -lambda L^+ e`` of :mod:`psvs_sim.control.pbvs` from the estimated error
  ``e = obs[:6]``.
* ``IBVSPolicy``: with a ``"features"`` observation: the twist ``v = -lambda L^+ (s - s*)``
  of :mod:`psvs_sim.control.ibvs` from the six LED pixels ``obs[:12]``.

Both divide the twist by the env's twist scale (``"twist"`` action mode), shrunk as a whole
(direction kept) when an axis would leave [-1, 1]. When the observation says the target is
not tracked (PBVS), or fewer than all six LED pixels are valid (IBVS), the action is zero:
the arm brakes within its limits and waits for the target.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.control.ibvs import INTERACTIONS, IBVSGoal, ibvs_twist
from psvs_sim.control.pbvs import saturate_twist, twist_from_error
from psvs_sim.errors import InvalidInputError
from psvs_sim.validation import finite_vector

#: The pose observation's layout: error (0:6), tracked flag (6).
_ERROR, _TRACKED = slice(0, 6), 6
#: The features observation's layout: pixels (u, v) of LEDs 0-2 in the left view, then the
#: right view (0:12), their validity flags (12:18).
_PIXELS, _VALID = slice(0, 12), slice(12, 18)


def _twist_scale(twist_scale) -> np.ndarray:
    scale = finite_vector(twist_scale, "twist_scale", 6)
    if np.any(scale <= 0):
        raise InvalidInputError("twist_scale entries must be > 0")
    return scale


def twist_action(twist: np.ndarray, twist_scale: np.ndarray) -> np.ndarray:
    """The env's normalised twist action of a camera twist: saturated as a whole, then scaled."""
    return (saturate_twist(twist, twist_scale) / twist_scale).astype(np.float32)


class PBVSPolicy:
    """PBVS for pose observations. ``twist_scale``: the env's (6,) twist of action 1.0."""

    def __init__(self, gain=1.0, twist_scale=(0.05, 0.05, 0.05, 0.05, 0.05, 0.05)):
        self.gain = gain
        self.twist_scale = _twist_scale(twist_scale)

    @classmethod
    def for_env(cls, env, gain=1.0) -> "PBVSPolicy":
        """The policy matched to an env's action scaling (the env must use action_mode='twist')."""
        base = env.unwrapped
        if getattr(base, "obs_mode", "pose") != "pose" or getattr(base, "action_mode", "twist") != "twist":
            raise InvalidInputError("PBVSPolicy needs obs_mode='pose' and action_mode='twist'")
        return cls(gain, base.twist_scale)

    def __call__(self, obs) -> np.ndarray:
        """One action (6,) for one observation, or (n, 6) for a batch (n, 20) of a vector env."""
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim == 2:
            return np.stack([self(row) for row in o])
        if o.ndim != 1 or o.shape[0] < 7:
            raise InvalidInputError(f"PBVSPolicy needs a 'pose' observation of shape (20,), got {o.shape}")
        if o[_TRACKED] < 0.5 or not np.isfinite(o[_ERROR]).all():
            return np.zeros(6, dtype=np.float32)
        return twist_action(twist_from_error(o[_ERROR], self.gain), self.twist_scale)


class IBVSPolicy:
    """IBVS for features observations.

    ``config``: the :class:`psvs_sim.optics.PSVSConfig` the features come from;
    ``leds_tob`` (3, 3): the LED positions in the TOB frame (``LedTarget.led_positions()``);
    ``T_cam_tob_desired``: the goal; ``gain``: a float or an ``AdaptiveGain``;
    ``interaction``: ``"current"``, ``"desired"`` or ``"mean"``; ``twist_scale``: the env's
    (6,) twist of action 1.0.
    """

    def __init__(self, config, leds_tob, T_cam_tob_desired, gain=1.0, interaction: str = "current",
                 twist_scale=(0.05, 0.05, 0.05, 0.05, 0.05, 0.05)):
        if interaction not in INTERACTIONS:
            raise InvalidInputError(f"interaction must be one of {list(INTERACTIONS)}, got {interaction!r}")
        self.config, self.gain, self.interaction = config, gain, interaction
        self.goal = IBVSGoal.at_pose(config, leds_tob, T_cam_tob_desired)
        if self.goal.xy.shape != (2, 3, 2):
            raise InvalidInputError(f"IBVSPolicy needs the three LEDs of the TOB, got {self.goal.xy.shape[1]}")
        self.twist_scale = _twist_scale(twist_scale)

    def __call__(self, obs) -> np.ndarray:
        """One action (6,) for one observation (18,), or (n, 6) for a batch (n, 18) of a vector env."""
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim == 2:
            return np.stack([self(row) for row in o])
        if o.shape != (18,):
            raise InvalidInputError(f"IBVSPolicy needs a 'features' observation of shape (18,), got {o.shape}")
        uv = o[_PIXELS].reshape(2, 3, 2)
        # Brake unless every LED is seen in both views and forms a target in front of the PSVS
        # (positive disparities): IBVS has no features to servo on otherwise.
        if not (np.all(o[_VALID] > 0.5) and np.isfinite(uv).all() and np.all(uv[0, :, 0] > uv[1, :, 0])):
            return np.zeros(6, dtype=np.float32)
        return twist_action(ibvs_twist(self.config, uv, self.goal, self.gain, self.interaction), self.twist_scale)
