"""``psvs-sim serve`` as a process (the port on stdout, SIGINT / SIGTERM), and the complex
image as the binary payload of an observation."""

import signal
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import address, running

import psvs_sim  # noqa: F401
from psvs_sim.remote import Client, RemoteError, Server
from psvs_sim.scenario import load_scenario

SERVE = "import sys; from psvs_sim.cli import main; sys.exit(main(sys.argv[1:]))"


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted (SIGINT)"),
                                             (signal.SIGTERM, 143, "terminated (SIGTERM)")])
def test_serve_prints_its_port_and_stops_on_a_signal(sig, code, word):
    proc = subprocess.Popen([sys.executable, "-c", SERVE, "serve", "--scenario", "paradigm1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(proc.stdout.readline())
        c = Client(("127.0.0.1", port), timeout_s=300)
        assert c.hello["scenario"]["name"] == "paradigm1"
        c.close()
    finally:
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == code and out == ""
    lines = err.strip().splitlines()
    assert lines[0].startswith("psvs-sim serve: listening on 127.0.0.1:")
    assert lines[-1].startswith(f"psvs-sim serve: {word}") and "Traceback" not in err


def test_the_image_arrives_as_the_payload_and_is_servo_v1s_image_observation():
    scn = load_scenario("paradigm1", sensor={"mode": "image", "observation_image_size_px": [160, 120]})
    with running(Server(scn)) as server:
        remote = gym.make("psvs_sim/Remote-v1", address=address(server), obs_mode="image", timeout_s=300)
        local = gym.make("psvs_sim/Servo-v1", scenario=scn, obs_mode="image")
        try:
            assert remote.observation_space == local.observation_space
            a = np.array([0.2, 0.0, 0.3, 0.0, 0.1, 0.0], dtype=np.float32)
            np.testing.assert_array_equal(remote.reset(seed=0)[0], local.reset(seed=0)[0])
            for _ in range(3):
                np.testing.assert_array_equal(remote.step(a)[0], local.step(a)[0])
        finally:
            remote.close()
            local.close()


def test_an_image_needs_a_rendering_sensor(lockstep_server):
    with pytest.raises(RemoteError) as err:
        Client(address(lockstep_server), image=True)
    assert (err.value.code, err.value.field) == ("bad_field", "image")
