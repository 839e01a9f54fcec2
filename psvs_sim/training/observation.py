"""Observation scaling for learning: each entry to about [-1, 1], in fixed units.

Servo-v1's and Track-v1's observations mix metres, radians, seconds and pixels
(:mod:`psvs_sim.envs.servo`'s tables), which a network's first layer would weigh by their
units. The scaling here is ``(obs - offset) / scale`` per entry:

* an entry with finite bounds: centred, its half range as the scale (joint angles, joint
  velocities, pixels, validity flags, quaternions);
* the PBVS error (``pose`` 0-5, ``state`` 0-5): no offset, :data:`ERROR_SCALE` (50 mm,
  0.05 rad): the rotation error is bounded by pi, which would squeeze the errors that
  decide success (below 0.5 deg) into a thousandth of the range;
* the frame age (``pose`` 7): :data:`AGE_SCALE_S`; positions in the base frame (``state``
  18-20, 25-27): 1 m.

Images are not scaled here (the CNN policies divide by 255 themselves). The scaling is a
function of the env's observation mode and space alone, so the offsets and scales written
into a policy's record give the same inputs in any other process.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from psvs_sim.errors import InvalidInputError

#: (m, m, m, rad, rad, rad): the PBVS error's scale.
ERROR_SCALE = np.array([0.05, 0.05, 0.05, 0.05, 0.05, 0.05])
AGE_SCALE_S = 0.1
POSITION_SCALE_M = 1.0
_ERROR, _AGE = slice(0, 6), 7
_STATE_POSITIONS = (slice(18, 21), slice(25, 28))


def observation_scaling(obs_mode: str, space: gym.spaces.Box) -> tuple[np.ndarray, np.ndarray] | None:
    """``(offset, scale)`` for a Servo/Track observation of ``obs_mode`` in ``space``, or
    None for images (module docstring)."""
    if obs_mode == "image":
        return None
    if obs_mode not in ("pose", "features", "state"):
        raise InvalidInputError(f"no observation scaling for obs_mode {obs_mode!r}")
    low, high = np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
    bounded = np.isfinite(low) & np.isfinite(high)
    low, high = np.where(bounded, low, 0.0), np.where(bounded, high, np.nan)
    offset, scale = np.where(bounded, (high + low) / 2.0, 0.0), (high - low) / 2.0
    if obs_mode in ("pose", "state"):
        offset[_ERROR], scale[_ERROR] = 0.0, ERROR_SCALE
    if obs_mode == "pose":
        scale[_AGE] = AGE_SCALE_S
    if obs_mode == "state":
        for s in _STATE_POSITIONS:
            scale[s] = POSITION_SCALE_M
    scale = np.where(scale > 0, scale, 1.0)  # a fixed entry (low == high) passes unscaled
    if not np.isfinite(scale).all():
        raise InvalidInputError(f"obs_mode {obs_mode!r}: entries {np.flatnonzero(~np.isfinite(scale)).tolist()} "
                                "have no bounds and no unit of their own")
    return offset, scale


class ScaledObservation(gym.ObservationWrapper):
    """``(obs - offset) / scale`` (float32), with the space's bounds mapped the same way."""

    def __init__(self, env: gym.Env, offset: np.ndarray, scale: np.ndarray):
        super().__init__(env)
        self.offset, self.scale = np.asarray(offset, dtype=np.float64), np.asarray(scale, dtype=np.float64)
        space = env.observation_space
        if self.offset.shape != space.shape or self.scale.shape != space.shape:
            raise InvalidInputError(f"observation scaling of shape {self.offset.shape} for observations of shape "
                                    f"{space.shape}")
        low = ((space.low - self.offset) / self.scale).astype(np.float32)
        high = ((space.high - self.offset) / self.scale).astype(np.float32)
        self.observation_space = gym.spaces.Box(low, high, space.shape, np.float32)

    def observation(self, observation):
        return scale_observation(observation, self.offset, self.scale)


def scale_observation(obs, offset: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``(obs - offset) / scale`` as float32 (the learner's input)."""
    return ((np.asarray(obs, dtype=np.float64) - offset) / scale).astype(np.float32)
