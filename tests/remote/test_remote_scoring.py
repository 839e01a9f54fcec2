"""Scoring a controller behind a socket: the caller's episodes, played with a controller
client over the same protocol, give what the same controller gives in-process."""

import threading

import gymnasium as gym
import numpy as np
import pytest
from conftest import Raw

import psvs_sim  # noqa: F401
from psvs_sim.control.policy import PBVSPolicy
from psvs_sim.errors import ControllerError
from psvs_sim.remote import Client
from psvs_sim.remote.observation import pose_vector
from psvs_sim.remote.scoring import ControllerPort

SEEDS = (3, 4)


def _pbvs_client(address, seen: list) -> None:
    """A controller in its own thread: PBVS on the observation messages until the run is over."""
    c = Client(address, timeout_s=300)
    policy = PBVSPolicy(1.0, c.hello["action"]["scale"])
    while True:
        obs = c.reset()
        if obs["type"] == "closed":
            seen.append(obs)
            break
        seen.append(obs["episode"])
        while not (obs["terminated"] or obs["truncated"]):
            obs = c.act(obs["cycle"], policy(pose_vector(obs)))
    c.conn.close()


@pytest.fixture(scope="module")
def env():
    e = gym.make("psvs_sim/Servo-v1", max_episode_steps=300)
    yield e
    e.close()


def _finals(steps):
    return [(len(s), s[-1][4]["true_position_error_mm"], s[-1][4]["is_success"], sum(x[1] for x in s[1:]))
            for s in steps]


def test_a_remote_pbvs_scores_as_the_in_process_one(env):
    port = ControllerPort()
    seen: list = []
    thread = threading.Thread(target=_pbvs_client, args=(port.address, seen), daemon=True)
    thread.start()
    port.accept(env, timeout_s=300)
    remote = [list(port.play(env, seed, variation="base")) for seed in SEEDS]
    port.close()
    thread.join(60)
    local = []
    policy = PBVSPolicy.for_env(env)
    for seed in SEEDS:
        obs, info = env.reset(seed=seed)
        steps = [(obs, None, False, False, info)]
        while not (steps[-1][2] or steps[-1][3]):
            obs, r, term, trunc, info = env.step(policy(obs))
            steps.append((obs, r, term, trunc, info))
        local.append(steps)
    assert _finals(remote) == _finals(local)
    for r, l in zip(remote, local):
        np.testing.assert_array_equal([s[0] for s in r], [s[0] for s in l])
    assert seen[:2] == [{"seed": s, "index": i, "variation": "base"} for i, s in enumerate(SEEDS)]
    assert seen[2]["type"] == "closed" and seen[2]["episodes"] == 2


def test_a_controller_that_names_a_seed_is_told_and_one_that_vanishes_ends_its_episode(env):
    port = ControllerPort()
    raw = Raw(port)
    raw.send({"type": "hello", "protocol": "psvs_sim.remote", "version": 1})
    port.accept(env, timeout_s=60)
    assert raw.receive()["type"] == "hello"
    episode = port.play(env, 0)
    raw.send({"type": "reset", "seed": 9})
    raw.send({"type": "reset"})
    next(episode)
    assert (raw.receive()["field"], raw.receive()["cycle"]) == ("seed", 0)
    for k in range(10):
        raw.send({"type": "act", "cycle": k, "action": [1, 1, 1, 1, 1, 1]})
        next(episode)
        obs = raw.receive()
    assert max(map(abs, obs["joints"]["qd_rad_s"])) > 0.01
    raw.close()
    with pytest.raises(ControllerError) as err:
        next(episode)
    assert err.value.reason == "controller_disconnected"
    world, limits = env.unwrapped.session.world, env.unwrapped.session.limits
    assert np.abs(world.qd).max() < 1e-3 and limits.contains(world.q)
    port.close()
