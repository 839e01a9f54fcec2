"""The rates of the robot-in-the-loop cycle (:class:`Timing`), a field of every scenario."""

from __future__ import annotations

from dataclasses import dataclass

from psvs_sim.errors import InvalidInputError
from psvs_sim.validation import positive


@dataclass(frozen=True)
class Timing:
    """Rates of the loop (seconds, Hz). ``control_dt`` must be a multiple of ``physics_dt``.

    A frame exposed at ``t`` is available to the controller at ``t + latency_s + j``, ``j``
    drawn uniformly in ``[0, latency_jitter_s]`` per frame (the run's seeded disturbance
    generator).
    """

    physics_dt: float = 0.002
    camera_rate_hz: float = 60.0
    latency_s: float = 1.0 / 60.0
    control_dt: float = 0.028
    latency_jitter_s: float = 0.0

    def __post_init__(self):
        positive(self.physics_dt, "Timing.physics_dt")
        positive(self.camera_rate_hz, "Timing.camera_rate_hz")
        positive(self.latency_s, "Timing.latency_s", strict=False)
        positive(self.control_dt, "Timing.control_dt")
        positive(self.latency_jitter_s, "Timing.latency_jitter_s", strict=False)
        n = self.control_dt / self.physics_dt
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise InvalidInputError(
                f"Timing.control_dt ({self.control_dt}) must be a whole multiple of physics_dt ({self.physics_dt})"
            )

    @property
    def substeps(self) -> int:
        return int(round(self.control_dt / self.physics_dt))

    def to_dict(self) -> dict:
        return {
            "physics_dt_s": self.physics_dt,
            "camera_rate_hz": self.camera_rate_hz,
            "latency_s": self.latency_s,
            "latency_jitter_s": self.latency_jitter_s,
            "control_dt_s": self.control_dt,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Timing":
        return cls(physics_dt=d["physics_dt_s"], camera_rate_hz=d["camera_rate_hz"], latency_s=d["latency_s"],
                   control_dt=d["control_dt_s"], latency_jitter_s=d["latency_jitter_s"])
