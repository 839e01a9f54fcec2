"""psvs_sim: a robot-in-the-loop simulator of the pseudostereo-vision system (PSVS).

Importing the package sets ``MUJOCO_GL=egl`` when the user has not chosen a
backend (headless first), and registers the Gymnasium environments
``psvs_sim/Servo-v1``, ``psvs_sim/Track-v1`` and ``psvs_sim/Replay-v1``.
"""

import os

# Must happen before anything imports mujoco: the GL backend is chosen at import.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

from psvs_sim._registration import register_envs  # noqa: E402

register_envs()


def __getattr__(name):
    # Lazy so that `import psvs_sim` stays cheap and never pulls in MuJoCo,
    # Pinocchio or Ruckig for users who only want the optics or perception.
    if name == "PBVSPolicy":
        from psvs_sim.control.policy import PBVSPolicy

        return PBVSPolicy
    raise AttributeError(f"module 'psvs_sim' has no attribute {name!r}")
