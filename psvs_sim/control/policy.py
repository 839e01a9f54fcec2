"""``PBVSPolicy``: the PBVS law as a policy for ``psvs_sim/Servo-v1`` (the baseline).

``action = policy(obs)`` with a ``"pose"`` observation: the twist ``v = -lambda L^+ e`` of
:mod:`psvs_sim.control.pbvs` from the estimated error ``e = obs[:6]``, divided by the env's
twist scale (``"twist"`` action mode) and shrunk as a whole (direction kept) when an axis
would leave [-1, 1]. When the observation says the target is not tracked, the action is
zero: the arm brakes within its limits and waits for the target.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.control.pbvs import saturate_twist, twist_from_error
from psvs_sim.errors import InvalidInputError
from psvs_sim.validation import finite_vector

#: The pose observation's layout: error (0:6), tracked flag (6).
_ERROR, _TRACKED = slice(0, 6), 6


class PBVSPolicy:
    """PBVS for pose observations. ``twist_scale``: the env's (6,) twist of action 1.0."""

    def __init__(self, gain=1.0, twist_scale=(0.05, 0.05, 0.05, 0.05, 0.05, 0.05)):
        self.gain = gain
        self.twist_scale = finite_vector(twist_scale, "twist_scale", 6)
        if np.any(self.twist_scale <= 0):
            raise InvalidInputError("twist_scale entries must be > 0")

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
        twist = saturate_twist(twist_from_error(o[_ERROR], self.gain), self.twist_scale)
        return (twist / self.twist_scale).astype(np.float32)
