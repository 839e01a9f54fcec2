"""Gymnasium registration of the psvs_sim environments (entry points are lazy strings)."""

from functools import partial

import gymnasium

_ENVS = {
    "psvs_sim/Servo-v1": ("psvs_sim.envs.servo:ServoEnv", 500),
    "psvs_sim/Track-v1": ("psvs_sim.envs.track:TrackEnv", 1300),
    "psvs_sim/Replay-v1": ("psvs_sim.envs.replay:ReplayEnv", 2600),
    # the server's Servo-v1 truncates its episodes; no second limit on this side
    "psvs_sim/Remote-v1": ("psvs_sim.remote.env:RemoteEnv", None),
}
#: The envs ``gym.make_vec`` runs in psvs_sim's own vector env by default.
_VECTOR = ("psvs_sim/Servo-v1", "psvs_sim/Track-v1", "psvs_sim/Replay-v1")


def _make_vector(env_id: str, num_envs: int, **kwargs):
    """``gym.make_vec``'s creator for ``env_id``: :class:`psvs_sim.envs.vector.PSVSVectorEnv`."""
    # imported on use, as the entry points are: registering the envs loads none of them
    from psvs_sim.envs.vector import PSVSVectorEnv

    return PSVSVectorEnv(env_id, num_envs, **kwargs)


def register_envs() -> None:
    for env_id, (entry_point, max_steps) in _ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps,
                               vector_entry_point=partial(_make_vector, env_id) if env_id in _VECTOR else None)
