"""Realtime mode: the server advances on its own clock; a command missing at a cycle's
deadline is a miss, the last command is held, and the watchdog brakes after N misses."""

import pytest
from conftest import connect, running

from psvs_sim.remote import Server

WATCHDOG = 3


@pytest.fixture(scope="module")
def realtime_server():
    with running(Server("paradigm1", mode="realtime", watchdog_cycles=WATCHDOG)) as server:
        yield server


def test_a_silent_client_misses_every_deadline_and_the_watchdog_brakes(realtime_server):
    c = connect(realtime_server)
    try:
        assert c.hello["mode"] == "realtime" and c.hello["watchdog_cycles"] == WATCHDOG
        obs = c.reset(seed=0)
        # a prompt client first, to set the arm moving (misses on a loaded machine do not matter here)
        for _ in range(40):
            c.send_act(obs["cycle"], [0, 0, 0.5, 0, 0, 0])  # along the optical axis: the TOB stays in view
            obs = c.newest()
        assert max(map(abs, obs["joints"]["qd_rad_s"])) > 0.01
        silent = [c.receive() for _ in range(WATCHDOG + 60)]  # then silence
        assert [o["cycle"] for o in silent] == list(range(obs["cycle"] + 1, obs["cycle"] + len(silent) + 1))
        assert all(o["deadline_missed"] for o in silent)
        braking = [o["watchdog_braking"] for o in silent]
        assert braking == [False] * (WATCHDOG - 1) + [True] * (len(silent) - WATCHDOG + 1)
        assert max(map(abs, silent[-1]["joints"]["qd_rad_s"])) < 1e-3  # braked to rest
        closed = c.close()
    except BaseException:
        c.close()
        raise
    t = closed["timing"]
    assert t["mode"] == "realtime" and t["deadline_misses"] >= len(silent) and t["watchdog_trips"] >= 1
    assert t["cycles"] >= obs["cycle"] + len(silent) and t["cycle_jitter_ms"]["n"] == t["cycles"]
    assert closed["arm"]["at_rest"] and closed["arm"]["within_limits"]


def test_a_held_command_keeps_the_arm_moving_until_the_watchdog(realtime_server):
    c = connect(realtime_server)
    try:
        obs = c.reset(seed=1)
        c.send_act(0, [0, 0, 1, 0, 0, 0])  # one command, then silence
        obs = [c.receive() for _ in range(WATCHDOG + 40)]
    finally:
        c.close()
    # until the watchdog trips the arm keeps to that command (it is moving), after it it brakes
    tripped = next(i for i, o in enumerate(obs) if o["watchdog_braking"])
    assert max(map(abs, obs[tripped - 1]["joints"]["qd_rad_s"])) > 1e-3
    assert max(map(abs, obs[-1]["joints"]["qd_rad_s"])) < 1e-3
