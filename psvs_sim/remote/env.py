"""``psvs_sim/Remote-v1``: a Servo-v1 env that runs in a ``psvs-sim serve`` process.

``gymnasium.make("psvs_sim/Remote-v1", address="tcp://127.0.0.1:PORT")`` connects to a
lockstep server and behaves as ``psvs_sim/Servo-v1`` of the server's scenario: the same
action space and modes, the same ``"pose"`` and ``"features"`` observations (and
``"image"`` when the server's sensor renders), the same rewards, ``info`` and episode end,
all computed by the server's env. One step is one ``act`` / observation round trip.

Arguments: ``address`` (``tcp://HOST:PORT``), ``obs_mode`` (``"pose"``, ``"features"``,
``"image"``), ``action_mode`` (``"twist"``, ``"joint"``), ``token`` (a server on another host
needs it), ``scenario`` (overrides of the server's scenario fields, sent with every reset),
``timeout_s``. Non-finite actions brake the arm, as in Servo-v1. ``close()`` keeps the
server's figures of the connection in :attr:`closed_reply`.

Version History: v1: initial release (protocol ``psvs_sim.remote`` v1).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from psvs_sim.errors import InvalidInputError
from psvs_sim.remote.client import Client
from psvs_sim.remote.observation import features_vector, info_of, pose_vector

OBS_MODES = ("pose", "features", "image")


class RemoteEnv(gym.Env):
    metadata = {"render_modes": [], "render_fps": 1 / 0.028}

    def __init__(self, address: str, *, obs_mode: str = "pose", action_mode: str = "twist", token: str | None = None,
                 scenario: dict | None = None, timeout_s: float = 60.0):
        if obs_mode not in OBS_MODES:
            raise InvalidInputError(f"obs_mode must be one of {list(OBS_MODES)}, got {obs_mode!r}")
        if scenario is not None and not isinstance(scenario, dict):
            raise InvalidInputError("scenario must be a dict of scenario field overrides")
        self.obs_mode, self.action_mode, self._overrides = obs_mode, action_mode, scenario or {}
        self.client = Client(address, token=token, action_mode=action_mode, image=obs_mode == "image",
                             timeout_s=timeout_s)
        hello = self.client.hello
        if hello["mode"] != "lockstep":
            self.client.close()
            raise InvalidInputError(f"RemoteEnv needs a lockstep server; {address} runs {hello['mode']!r}")
        self.hello, self.closed_reply = hello, None
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / hello["control_dt_s"]}
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.observation_space = self._observation_space()
        self._cycle = 0

    def _observation_space(self) -> spaces.Box:
        o = self.hello["observation"]
        lo_q, hi_q = np.array(o["joint_lower_rad"]), np.array(o["joint_upper_rad"])
        v_lim = np.array(o["joint_velocity_limit_rad_s"])
        if self.obs_mode == "pose":
            lo = np.concatenate([np.full(3, -np.inf), np.full(3, -np.pi), [0.0, 0.0], lo_q, -v_lim])
            hi = np.concatenate([np.full(3, np.inf), np.full(3, np.pi), [1.0, np.inf], hi_q, v_lim])
            return spaces.Box(lo, hi, dtype=np.float64)
        if self.obs_mode == "features":
            w, h = o["sensor_px"]
            return spaces.Box(np.concatenate([np.full(12, -0.5), np.zeros(6)]),
                              np.concatenate([np.tile([w - 0.5, h - 0.5], 6), np.ones(6)]), dtype=np.float64)
        img = self.hello["image"]
        return spaces.Box(0, 255, (img["height_px"], img["width_px"], 1), np.uint8)

    @property
    def twist_scale(self) -> np.ndarray:
        """(6,) physical twist (m/s, rad/s) of action 1.0 per axis in ``"twist"`` mode."""
        return np.array(self.hello["action"]["scale"], dtype=float)

    def _observation(self, msg: dict):
        self._cycle = msg["cycle"]
        if self.obs_mode == "pose":
            return pose_vector(msg)
        if self.obs_mode == "features":
            return features_vector(msg, self.observation_space.low, self.observation_space.high)
        return msg["image"]["pixels"].reshape(self.observation_space.shape).copy()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        msg = self.client.reset(seed=seed, scenario=self._overrides, options=options)
        return self._observation(msg), info_of(msg)

    def step(self, action):
        a = np.asarray(action)
        if a.dtype.kind not in "biuf" or a.shape != (6,):
            raise InvalidInputError(f"action must be 6 real numbers, got shape {a.shape} of dtype {a.dtype}")
        msg = self.client.act(self._cycle, a)
        return self._observation(msg), float(msg["reward"]), bool(msg["terminated"]), bool(msg["truncated"]), \
            info_of(msg)

    def close(self):
        if self.client is not None:
            self.closed_reply = self.client.close()
            self.client = None
