"""Normalised actions of the Gymnasium environments -> the loop's joint velocity target.

One rule for every env that drives the arm (Servo-v1, Track-v1, Replay-v1): a wrong shape, a
complex or a non-numeric action is an ``InvalidInputError``; a non-finite action never reaches the actuators (the arm brakes
within its limits and the step reports it); values are clipped to [-1, 1] and scaled to a
camera twist (``"twist"``, through the DLS resolver) or joint velocities (``"joint"``,
times the velocity limits); the loop's Ruckig limiter bounds the result either way.
"""

from __future__ import annotations

import numpy as np

from psvs_sim.errors import InvalidInputError


def apply_action(loop, resolver, action, action_mode: str, twist_scale: np.ndarray, velocity_limits: np.ndarray):
    """Command ``loop`` for its next cycle; returns ``(a, nonfinite)``, ``a`` the clipped action used."""
    raw = np.asarray(action)
    if raw.dtype.kind not in "biuf":
        raise InvalidInputError(f"action must be real numbers, got an array of dtype {raw.dtype}")
    a = raw.astype(np.float64, copy=False)
    if a.shape != (6,):
        raise InvalidInputError(f"action must have shape (6,), got {a.shape}")
    if not np.isfinite(a).all():
        loop.stop()
        return np.zeros(6), True
    a = np.minimum(np.maximum(a, -1.0), 1.0)
    if action_mode == "twist":
        loop.command(resolver.joint_velocities_unchecked(loop.world.q, a * twist_scale))
    else:
        loop.command(a * velocity_limits)
    return a, False
