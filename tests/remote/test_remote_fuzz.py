"""Protocol fuzz through a real server: every malformed message gets an error naming the
problem and changes nothing, the connection stays usable, and a client that vanishes leaves
the arm at rest within its limits."""

import json
import random
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from conftest import Raw, address

from psvs_sim.remote import MAX_LINE_BYTES

ACT = {"type": "act", "cycle": 0, "action": [0.2, 0.1, -0.1, 0.05, 0.0, 0.1]}

# (raw line without its newline, expected code, expected field)
MALFORMED = [
    (b'{"type": "act", "cyc', "bad_json", None),  # truncated
    (b'{"type": "act", "cycle": 0, "action": [NaN, 0, 0, 0, 0, 0]}', "bad_json", None),
    (b'{"type": "act", "cycle": 0, "action": [Infinity, 0, 0, 0, 0, 0]}', "bad_json", None),
    (b'{"type": "act", "cycle": 0, "action": [1e400, 0, 0, 0, 0, 0]}', "bad_field", "action[0]"),
    (b'{"type": "act", "cycle": 0, "action": [0, 0, "x", 0, 0, 0]}', "bad_field", "action[2]"),
    (b'{"type": "act", "cycle": 0, "action": [0, 0, 0, true, 0, 0]}', "bad_field", "action[3]"),
    (b'{"type": "act", "cycle": 0, "action": [0, 0, 0, 0, 0]}', "bad_field", "action"),
    (b'{"type": "act", "cycle": 0, "action": {"vx": 1}}', "bad_field", "action"),
    (b'{"type": "act", "cycle": "0", "action": [0, 0, 0, 0, 0, 0]}', "bad_field", "cycle"),
    (b'{"type": "act", "cycle": 0.5, "action": [0, 0, 0, 0, 0, 0]}', "bad_field", "cycle"),
    (b'{"type": "act", "action": [0, 0, 0, 0, 0, 0]}', "bad_field", "cycle"),
    (b'{"type": "act", "cycle": 0, "action": [0, 0, 0, 0, 0, 0], "speed": 2}', "bad_field", "speed"),
    (b'{"type": "act", "type": "act", "cycle": 0, "action": [0, 0, 0, 0, 0, 0]}', "bad_json", None),
    (b'{"type": "fly"}', "unknown_type", "type"),
    (b'{"type": 7}', "bad_field", "type"),
    (b'{"cycle": 0}', "bad_field", "type"),
    (b'[1, 2, 3]', "bad_json", None),
    (b'"act"', "bad_json", None),
    (b'', "bad_json", None),
    (b'\xff\xfe{"type": "act"}', "bad_json", None),
    (b'{"type": "hello", "protocol": "psvs_sim.remote", "version": 1}', "out_of_order", "type"),
    (b'{"type": "reset", "seed": -1}', "bad_field", "seed"),
    (b'{"type": "reset", "seed": true}', "bad_field", "seed"),
    (b'{"type": "reset", "seed": 0, "scenario": [1]}', "bad_field", "scenario"),
    (b'{"type": "reset", "seed": 0, "scenario": {"timing": {"latency_s": "soon"}}}', "bad_scenario", "scenario"),
    (b'{"type": "reset", "seed": 0, "options": {"initial_state": [0, 0]}}', "bad_field", "options"),
    (b'{"type": "close", "now": true}', "bad_field", "now"),
    (b'[' * 100_000 + b']' * 100_000, "line_too_long", None),
    (b'[' * 20_000 + b']' * 20_000, "bad_json", None),  # nested too deep for the parser
]


@pytest.fixture()
def raw(lockstep_server):
    client = Raw(lockstep_server)
    assert client.hello()["type"] == "hello"
    first = client.request({"type": "reset", "seed": 2})
    assert first["cycle"] == 0
    yield client
    client.close()
    _wait_idle(lockstep_server)


def _wait_idle(server):
    for _ in range(200):
        if not server.serving:
            return
        time.sleep(0.05)
    raise AssertionError("the server still serves a client that has gone")


def _arm(server):
    world = server.env_for("twist", {}).unwrapped.session.world
    limits = server.env_for("twist", {}).unwrapped.session.limits
    return np.abs(world.qd).max(), limits.contains(world.q)


def test_each_malformed_message_gets_an_error_naming_it_and_changes_nothing(raw):
    step = raw.request(ACT)
    assert step["cycle"] == 1
    for line, code, field in MALFORMED:
        raw.send_bytes(line + b"\n")
        reply = raw.receive()
        assert reply["type"] == "error", line[:60]
        assert (reply["code"], reply["field"]) == (code, field), (line[:60], reply)
        assert reply["message"]
        # the connection is usable and the bad message did not advance the episode
        nxt = raw.request({**ACT, "cycle": step["cycle"]})
        assert nxt["type"] == "observation" and nxt["cycle"] == step["cycle"] + 1, line[:60]
        step = nxt


def test_an_oversized_line_is_refused_at_the_limit_and_skipped_to_its_newline(raw):
    raw.send_bytes(b'{"type": "act", "pad": "' + b"x" * (MAX_LINE_BYTES + 10))
    reply = raw.receive()  # told before the line ends
    assert reply["code"] == "line_too_long" and str(MAX_LINE_BYTES) in reply["message"]
    raw.send_bytes(b"x" * 50_000 + b'"}\n')  # the rest of that line: skipped silently
    assert raw.request(ACT)["cycle"] == 1
    ok = json.dumps(ACT | {"cycle": 1}).encode()
    raw.send_bytes(ok + b" " * (MAX_LINE_BYTES - len(ok)) + b"\n")  # exactly at the limit: taken
    assert raw.receive()["cycle"] == 2


def test_random_corruptions_of_a_valid_line(raw):
    rng = random.Random(17)
    good = json.dumps(ACT).encode()
    cycle = 0
    for _ in range(300):
        line = bytearray(good[:rng.randrange(1, len(good) + 1)])  # truncated
        for _ in range(rng.randrange(0, 4)):  # and bytes replaced (never by a newline)
            line[rng.randrange(len(line))] = rng.choice([b for b in range(256) if b != 10])
        raw.send_bytes(bytes(line) + b"\n")
        reply = raw.receive()
        if reply["type"] == "observation":  # still a valid act
            cycle = reply["cycle"]
            continue
        assert reply["type"] == "error" and reply["code"] in ("bad_json", "bad_field", "unknown_type", "out_of_order")
        assert raw.request({**ACT, "cycle": cycle})["cycle"] == cycle + 1
        cycle += 1


def test_a_disconnect_inside_a_line_leaves_the_arm_at_rest(lockstep_server):
    raw = Raw(lockstep_server)
    raw.hello()
    raw.request({"type": "reset", "seed": 0})
    for k in range(15):
        obs = raw.request({"type": "act", "cycle": k, "action": [1, 1, 1, 1, 1, 1]})
    assert max(abs(v) for v in obs["joints"]["qd_rad_s"]) > 0.01  # moving
    raw.send_bytes(b'{"type": "act", "cycle": 15, "act')
    raw.close()
    _wait_idle(lockstep_server)
    speed, within = _arm(lockstep_server)
    assert speed < 1e-3 and within


CLIENT = textwrap.dedent("""
    import sys
    from psvs_sim.remote import Client
    c = Client(sys.argv[1], timeout_s=300)
    obs = c.reset(seed=4)
    for k in range(20):
        obs = c.act(k, [-1, 1, 1, -1, 1, 1])
    print(max(abs(v) for v in obs["joints"]["qd_rad_s"]), flush=True)
    c.send_act(20, [-1, 1, 1, -1, 1, 1])
    sys.stdin.read()
""")


def test_a_client_killed_mid_motion_leaves_the_arm_at_rest_within_its_limits(lockstep_server):
    proc = subprocess.Popen([sys.executable, "-c", CLIENT, address(lockstep_server)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        speed_before = float(proc.stdout.readline())
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    assert speed_before > 0.01
    _wait_idle(lockstep_server)
    speed, within = _arm(lockstep_server)
    assert speed < 1e-3 and within
    from psvs_sim.remote import Client
    hello = Client(address(lockstep_server)).hello  # the next client is told so too
    assert hello["arm"]["at_rest"] and hello["arm"]["within_limits"]
