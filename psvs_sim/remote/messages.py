"""The server's side of each message, shared by the robot server (:mod:`psvs_sim.remote.server`,
the client owns the episodes) and the controller port (:mod:`psvs_sim.remote.scoring`, the
caller owns them): checking a client message, and building a reply from a Servo-v1 env."""

from __future__ import annotations

import hmac

import numpy as np

import psvs_sim
from psvs_sim.remote import protocol as P
from psvs_sim.remote.arm import arm_state
from psvs_sim.remote.observation import OBSERVATION_LAYOUT, image_of, observation_message

ACTION_MODES = ("twist", "joint")
MAX_SEED = 2**63 - 1
BRAKE = np.full(6, np.nan)  # Servo-v1's brake action: a non-finite action never reaches the actuators


def message_type(msg: dict, greeted: bool) -> str:
    """The type of a client message, known and in order with respect to ``hello``."""
    kind = msg["type"]
    if kind not in P.CLIENT_TYPES:
        raise P.ProtocolError("unknown_type", f"unknown message type {kind!r}; known: {list(P.CLIENT_TYPES)}", "type")
    if kind != "hello" and not greeted:
        raise P.ProtocolError("out_of_order", f"{kind} before hello: send hello first", "type")
    if kind == "hello" and greeted:
        raise P.ProtocolError("out_of_order", "hello was already sent on this connection", "type")
    return kind


def parse_hello(msg: dict, token: str | None) -> tuple[str, bool]:
    """``(action_mode, image)`` of a ``hello``; the token compared in constant time."""
    P.known_fields(msg, ("protocol", "version", "token", "action_mode", "image"))
    if P.string(P.require(msg, "protocol"), "protocol") != P.PROTOCOL:
        raise P.ProtocolError("bad_field", f"protocol must be {P.PROTOCOL!r}, got {msg['protocol']!r}", "protocol")
    version = P.integer(P.require(msg, "version"), "version", 0, 2**31 - 1)
    if version != P.VERSION:
        raise P.ProtocolError("bad_field", f"this server speaks version {P.VERSION}, not {version}", "version")
    if token is not None:
        given = msg.get("token")
        if not isinstance(given, str) or not hmac.compare_digest(given.encode(), token.encode()):
            raise P.ProtocolError("unauthorized", "a valid token is required", "token")
    return (P.choice(msg.get("action_mode", "twist"), "action_mode", ACTION_MODES),
            P.boolean(msg.get("image", False), "image"))


def parse_reset(msg: dict) -> tuple[int | None, dict, dict | None]:
    """``(seed, scenario overrides, options)`` of a ``reset``."""
    P.known_fields(msg, ("seed", "scenario", "options"))
    seed = msg.get("seed")
    if seed is not None:
        P.integer(seed, "seed", 0, MAX_SEED)
    overrides = P.obj(msg.get("scenario", {}), "scenario")
    options = msg.get("options")
    if options is not None:
        P.obj(options, "options")
    return seed, overrides, options


def parse_act(msg: dict) -> tuple[int, np.ndarray]:
    """``(cycle, action)`` of an ``act``; a null action is the brake."""
    P.known_fields(msg, ("cycle", "action"))
    cycle = P.integer(P.require(msg, "cycle"), "cycle", 0, MAX_SEED)
    raw = P.require(msg, "action")
    return cycle, BRAKE if raw is None else np.array(P.number_list(raw, "action", 6))


def image_size(env, want_image: bool) -> tuple[int, int] | None:
    """(height, width) of the image observations a client asked for (None if it did not)."""
    if not want_image:
        return None
    base = env.unwrapped
    if base.scenario.sensor.mode != "image":
        raise P.ProtocolError("bad_field", f"image: the scenario's sensor is {base.scenario.sensor.mode!r} (no rendered "
                              "image); serve a scenario with sensor.mode 'image'", "image")
    size, cfg = base.scenario.sensor.observation_image_size_px, base.session.world.config
    w, h = (cfg.width_px, cfg.height_px) if size is None else size
    return h, w


def hello_reply(env, mode: str, action_mode: str, image_hw, watchdog_cycles: int) -> dict:
    base = env.unwrapped
    s, lim = base.session, base.session.limits
    cfg = s.world.config
    scale = base.twist_scale if action_mode == "twist" else np.asarray(lim.velocity, dtype=float)
    return {
        "type": "hello", "protocol": P.PROTOCOL, "version": P.VERSION, "package_version": psvs_sim.__version__,
        "mode": mode, "control_dt_s": base.scenario.timing.control_dt, "watchdog_cycles": watchdog_cycles,
        "max_line_bytes": P.MAX_LINE_BYTES, "max_episode_steps": env.spec.max_episode_steps,
        "scenario": base.scenario.to_dict(),
        "action": {"mode": action_mode, "shape": [6], "low": -1.0, "high": 1.0, "scale": scale.tolist(),
                   "units": ("camera twist vx, vy, vz (m/s), wx, wy, wz (rad/s), camera frame, at action 1.0"
                             if action_mode == "twist" else "joint velocities q1..q6 (rad/s) at action 1.0")},
        "observation": {"layout": OBSERVATION_LAYOUT, "sensor_px": [cfg.width_px, cfg.height_px],
                        "joint_lower_rad": list(lim.lower), "joint_upper_rad": list(lim.upper),
                        "joint_velocity_limit_rad_s": list(lim.velocity)},
        "image": None if image_hw is None else {"width_px": image_hw[1], "height_px": image_hw[0], "format": "gray8"},
        "arm": arm_state(s.loop),
    }


def observation_reply(env, obs, cycle: int, reward, terminated: bool, truncated: bool, info: dict, image_hw,
                      **extra) -> tuple[dict, bytes]:
    """An ``observation`` message and its image payload (empty unless ``image_hw``)."""
    msg = observation_message(env, obs, cycle)
    msg.update(reward=reward, terminated=bool(terminated), truncated=bool(truncated), info=info, **extra)
    if image_hw is None:
        return msg, b""
    img = image_of(env, image_hw)
    payload = img.tobytes()
    msg["image"] = {"width_px": img.shape[1], "height_px": img.shape[0], "format": "gray8", "bytes": len(payload)}
    return msg, payload
