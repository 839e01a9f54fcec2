"""What an ``observation`` message carries, read from a Servo-v1 env, and its inverse: the
Gymnasium observation vector a :class:`~psvs_sim.remote.env.RemoteEnv` builds from it.

The server's env runs in ``"pose"`` observation mode: the message's pose, tracked flag,
frame age and joint state are that vector's entries as they are (so a remote run sees the
same numbers as an in-process one, to the last bit); the LED pixels, the pose's status,
sigma and ``T_cam_tob`` come from the newest frame of the same loop.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from psvs_sim.geometry import pose_to_state

#: The layout the ``hello`` reply announces (units in the names; docs/remote-protocol.md).
OBSERVATION_LAYOUT = {
    "cycle": "control cycles since the reset (0 at reset)",
    "sim_time_s": "simulated time since the reset (s)",
    "pose.status": "perception status of the newest frame: found | partial | ambiguous | lost",
    "pose.tracked": "true if the newest frame gave a pose (else error_m_rad holds the last pose seen)",
    "pose.error_m_rad": "estimated PBVS error: translation c*t_c (m) and theta*u of c*R_c (rad), camera frame",
    "pose.T_cam_tob_mm_deg": "the newest frame's TOB pose in the camera frame, (x, y, z mm, thx, thy, thz deg) "
                             "with R = Rz(thz) Ry(thy) Rx(thx); null unless tracked",
    "pose.sigma_mm_deg": "standard deviations of the pose's translation (mm) and rotation vector (deg), camera "
                         "frame; null unless tracked",
    "pose.frame_age_s": "age of the newest frame's exposure (s)",
    "features.uv_px": "the six LED centroids [u, v] (px): left view LEDs 0-2, then the right view; null where unknown",
    "joints.q_rad": "joint angles q1..q6 (rad)",
    "joints.qd_rad_s": "joint velocities (rad/s)",
    "image": "when asked for in hello: {width_px, height_px, format: gray8, bytes}; that many raw bytes follow the line",
}


def observation_message(env, obs: np.ndarray, cycle: int) -> dict:
    """The ``observation`` message of a Servo-v1 ``env`` (``obs_mode="pose"``) whose last
    observation is ``obs``."""
    res = env.unwrapped.session.loop.frame.result
    uv = np.concatenate([res.uv_left, res.uv_right])
    tracked = bool(obs[6] >= 0.5)
    sigma = None
    if tracked and res.covariance is not None:
        sd = np.sqrt(np.maximum(np.diag(res.covariance), 0.0))
        sigma = [*(sd[:3] * 1e3), *np.degrees(sd[3:])]
    return {
        "type": "observation",
        "cycle": cycle,
        "sim_time_s": float(env.unwrapped.session.loop.time),
        "pose": {
            "status": res.status,
            "tracked": tracked,
            "error_m_rad": obs[:6].tolist(),
            "T_cam_tob_mm_deg": pose_to_state(res.T_cam_tob).tolist() if tracked else None,
            "sigma_mm_deg": sigma,
            "frame_age_s": float(obs[7]),
        },
        "features": {"uv_px": [p.tolist() if np.isfinite(p).all() else None for p in uv]},
        "joints": {"q_rad": obs[8:14].tolist(), "qd_rad_s": obs[14:20].tolist()},
    }


def image_of(env, size_hw: tuple[int, int]) -> np.ndarray:
    """The newest frame's complex image at ``size_hw`` (area-averaged, as Servo-v1's image observation)."""
    img = env.unwrapped.session.loop.frame.image
    if img.shape[:2] != size_hw:
        img = cv2.resize(img, (size_hw[1], size_hw[0]), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img, dtype=np.uint8)


# ---------------------------------------------------------------------- client side
def pose_vector(msg: dict) -> np.ndarray:
    """Servo-v1's ``"pose"`` observation (20,) from an observation message."""
    p, j = msg["pose"], msg["joints"]
    return np.array([*p["error_m_rad"], 1.0 if p["tracked"] else 0.0, p["frame_age_s"], *j["q_rad"], *j["qd_rad_s"]],
                    dtype=np.float64)


def features_vector(msg: dict, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Servo-v1's ``"features"`` observation (18,): pixels (0 where unknown, within the
    space's bounds ``low``/``high``) and validity flags."""
    uv = msg["features"]["uv_px"]
    px = np.array([c for p in uv for c in (p if p is not None else (0.0, 0.0))], dtype=np.float64)
    valid = np.array([0.0 if p is None else 1.0 for p in uv])
    return np.concatenate([np.clip(px, low[:12], high[:12]), valid])


def info_of(msg: dict) -> dict:
    """The env's ``info`` from a message (JSON's nulls back to NaN for the numeric entries)."""
    return {k: (math.nan if v is None else v) for k, v in msg.get("info", {}).items()}
