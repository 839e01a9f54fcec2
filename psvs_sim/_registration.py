"""Gymnasium registration of the psvs_sim environments (entry points are lazy strings)."""

import gymnasium

_ENVS = {
    "psvs_sim/Servo-v1": ("psvs_sim.envs.servo:ServoEnv", 500),
    "psvs_sim/Track-v1": ("psvs_sim.envs.track:TrackEnv", 1300),
    "psvs_sim/Replay-v1": ("psvs_sim.envs.replay:ReplayEnv", 2600),
    # the server's Servo-v1 truncates its episodes; no second limit on this side
    "psvs_sim/Remote-v1": ("psvs_sim.remote.env:RemoteEnv", None),
}


def register_envs() -> None:
    for env_id, (entry_point, max_steps) in _ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps)
