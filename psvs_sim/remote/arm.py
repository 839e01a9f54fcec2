"""The arm's safe stop: brake to rest within the limits (the loop's Ruckig stop), and its
state as the protocol reports it."""

from __future__ import annotations

import numpy as np

#: Joint speed (rad/s) below which the arm counts as at rest.
REST_SPEED_RAD_S = 1e-3
#: Control cycles a brake may take at most (the PUMA 761 stops from its limits in under 2 s).
MAX_BRAKE_CYCLES = 500


def brake_to_rest(loop) -> int:
    """Brake ``loop``'s arm (zero velocity target through its limiter) until every joint is
    slower than :data:`REST_SPEED_RAD_S`; returns the cycles it took."""
    loop.stop()
    for n in range(MAX_BRAKE_CYCLES):
        if np.max(np.abs(loop.world.qd)) < REST_SPEED_RAD_S:
            return n
        loop.run_cycle()
    return MAX_BRAKE_CYCLES


def arm_state(loop) -> dict:
    """The arm as ``hello`` and ``closed`` report it."""
    q, qd = loop.world.q, loop.world.qd
    return {"q_rad": q.tolist(), "qd_rad_s": qd.tolist(), "max_speed_rad_s": float(np.max(np.abs(qd))),
            "at_rest": bool(np.max(np.abs(qd)) < REST_SPEED_RAD_S), "within_limits": bool(loop.limits.contains(q))}
