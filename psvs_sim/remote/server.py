"""The robot server of ``psvs_sim.remote`` v1: a Servo-v1 env driven over TCP by one client
at a time (docs/remote-protocol.md).

The server owns Servo-v1 envs (``gym.make``, ``obs_mode="pose"``, one per action mode and
scenario override) and drives them with the env's own ``reset`` and ``step``: there is no
second copy of the loop. Two timing modes:

* ``lockstep``: each ``act`` advances one control cycle and is answered by the next
  observation; simulated time stands still between messages.
* ``realtime``: the server advances one control cycle every ``control_dt`` of wall time on
  an absolute schedule and sends each observation unasked. The command for cycle ``k`` must
  arrive before cycle ``k``'s deadline (the next tick); a missing one is a deadline miss and
  the last command is held (the env re-resolves a held twist at the present joint angles, and
  its Ruckig limits bound it), and after ``watchdog_cycles`` misses in a row the arm brakes
  until a command arrives in time again, as a robot controller's watchdog would.

Whatever the client does (garbage, silence, a disconnect), a malformed message gets an error
reply naming its field and changes nothing, and a disconnect brakes the arm to rest within
its limits.
"""

from __future__ import annotations

import ipaddress
import json
import selectors
import socket
import sys
import time

import gymnasium as gym
import numpy as np

from psvs_sim.envs.cache import EnvCache
from psvs_sim.errors import InvalidInputError, PsvsSimError
from psvs_sim.progress import note
from psvs_sim.remote import messages as M
from psvs_sim.remote import protocol as P
from psvs_sim.remote.arm import arm_state, brake_to_rest
from psvs_sim.remote.framing import Connection
from psvs_sim.scenario import load_scenario
from psvs_sim.validation import int_in_range

MODES = ("lockstep", "realtime")
ENV_ID = "psvs_sim/Servo-v1"
DEFAULT_SCENARIO = "paradigm1_random"
DEFAULT_WATCHDOG_CYCLES = 3
#: A client that does not take an observation within this long is gone (s).
SEND_TIMEOUT_S = 2.0
#: How often an idle server looks at its stop flag (s).
POLL_S = 0.1
#: Envs kept (one per action mode and scenario override, most recently used last).
ENV_CACHE_SIZE = 4


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def percentiles_ms(samples_s: list[float]) -> dict | None:
    if not samples_s:
        return None
    a = np.asarray(samples_s) * 1e3
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max()),
            "n": int(a.size)}


class Server:
    """Listen on ``host:port`` (port 0: any free port, see :attr:`address`) and serve one
    client at a time; a second one gets a ``busy`` error. A ``host`` other than the loopback
    needs a ``token``, which every client's ``hello`` must then give (compared in constant time).

    The scenario's default env is built here, so that a bad scenario is refused before the
    port opens. :meth:`serve_forever` runs until :meth:`stop` (from another thread) or an
    exception (Ctrl-C); the arm is braked to rest and the sockets closed either way.
    """

    def __init__(self, scenario=None, *, host: str = "127.0.0.1", port: int = 0, mode: str = "lockstep",
                 token: str | None = None, watchdog_cycles: int = DEFAULT_WATCHDOG_CYCLES, log=None):
        if mode not in MODES:
            raise InvalidInputError(f"mode must be one of {list(MODES)}, got {mode!r}")
        if token is not None and (not isinstance(token, str) or not token):
            raise InvalidInputError("token must be a non-empty string")
        if not is_loopback(host) and token is None:
            raise InvalidInputError(f"--host {host} is not the loopback: serving it needs --token")
        self.mode, self.token = mode, token
        self.watchdog_cycles = int_in_range(watchdog_cycles, "watchdog_cycles", 1, 10_000)
        port = int_in_range(port, "port", 0, 65535)
        self.scenario = load_scenario(DEFAULT_SCENARIO if scenario is None else scenario)
        self._log = log if log is not None else sys.stderr
        self._envs = EnvCache(ENV_CACHE_SIZE)
        self.env_for("twist", {})
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            self._listener = socket.create_server((host, port), family=family)
        except OSError as exc:
            raise InvalidInputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.address = self._listener.getsockname()[:2]
        self._stopping = False
        self._link: _Link | None = None

    # ------------------------------------------------------------------ envs
    def env_for(self, action_mode: str, overrides: dict):
        """The Servo-v1 env of an action mode and scenario overrides (built once, kept)."""
        return self._envs.get((action_mode, json.dumps(overrides, sort_keys=True)), lambda: gym.make(
            ENV_ID, scenario=self.scenario, obs_mode="pose", action_mode=action_mode, **overrides))

    @property
    def serving(self) -> bool:
        """Whether a client is connected."""
        return self._link is not None

    # ------------------------------------------------------------------ loop
    def stop(self) -> None:
        """Ask :meth:`serve_forever` to return (thread-safe; it returns within :data:`POLL_S`)."""
        self._stopping = True

    def log(self, text: str) -> None:
        note("psvs-sim serve", text, stream=self._log)

    def serve_forever(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._listener, selectors.EVENT_READ, None)
        try:
            while not self._stopping:
                link = self._link
                wait = POLL_S if link is None else min(POLL_S, link.seconds_to_deadline())
                for key, _ in sel.select(max(wait, 0.0)):
                    if key.data is None:
                        self._accept(sel)
                    elif self._link is not None:
                        self._link.on_readable()
                if self._link is not None:
                    self._link.on_time()
                    if self._link.finished:
                        sel.unregister(self._link.conn.sock)
                        self._link.conn.close()
                        self._link = None
        finally:
            if self._link is not None:
                self._link.drop("the server is stopping")
                self._link.conn.close()
            sel.close()
            self._listener.close()
            self._envs.close()

    def _accept(self, sel) -> None:
        try:
            sock, peer = self._listener.accept()
        except OSError:
            return
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(SEND_TIMEOUT_S)
        conn = Connection(sock)
        if self._link is not None:
            try:
                conn.send(P.ProtocolError("busy", "the server is serving another client; one at a time").reply())
            except OSError:
                pass
            conn.close()
            self.log(f"{peer[0]}:{peer[1]} refused: busy")
            return
        self._link = _Link(self, conn, f"{peer[0]}:{peer[1]}")
        sel.register(sock, selectors.EVENT_READ, "client")
        self.log(f"{self._link.peer} connected")


class _Link:
    """One client's connection: its messages, its episode, its timing figures."""

    def __init__(self, server: Server, conn: Connection, peer: str):
        self.server, self.conn, self.peer = server, conn, peer
        self.realtime = server.mode == "realtime"
        self.dt = server.scenario.timing.control_dt
        self.env = None
        self.image_hw = None
        self.active = False  # an episode runs
        self.finished = False  # the connection is over
        self.cycle = 0
        self.cycles = self.episodes = 0
        self.deadline_misses = self.late_commands = self.watchdog_trips = self.overruns = 0
        self.jitter_s: list[float] = []
        self.step_s: list[float] = []
        self._deadline = float("inf")
        self._command = None
        self._held = np.zeros(6)
        self._misses_in_row = 0

    # ------------------------------------------------------------------ I/O
    def seconds_to_deadline(self) -> float:
        return self._deadline - time.monotonic() if self.active and self.realtime else float("inf")

    def send(self, msg: dict, payload: bytes = b"") -> None:
        if self.finished:
            return
        try:
            self.conn.send(msg, payload)
        except OSError:
            self.drop("the client stopped taking messages")

    def on_readable(self) -> None:
        try:
            alive = self.conn.fill()
        except TimeoutError:  # readable yet nothing came: look again at the next select
            return
        if not alive:
            self.drop("the client disconnected")
            return
        while not self.finished:
            line = self.conn.next_line()
            if line is None:
                return
            if isinstance(line, P.ProtocolError):
                self.send(line.reply())
                continue
            self.on_line(line)

    def on_line(self, line: bytes) -> None:
        try:
            self.handle(P.decode(line))
        except P.ProtocolError as exc:
            self.send(exc.reply())
            if exc.code == "unauthorized":
                self.drop("unauthorized")
        except Exception as exc:  # the server must outlive any message; the arm stops
            self._internal_error(exc)

    def _internal_error(self, exc: Exception) -> None:
        self.server.log(f"{self.peer}: internal error: {type(exc).__name__}: {exc}")
        self._brake()
        self.send(P.ProtocolError("internal_error", f"{type(exc).__name__}: {exc}; the arm was braked").reply())

    def drop(self, why: str) -> None:
        """End the connection: the arm brakes to rest within its limits."""
        if self.finished:
            return
        self.finished = True
        self._brake()
        arm = arm_state(self.env.unwrapped.session.loop) if self.env is not None else None
        rest = "" if arm is None else (f"; arm at rest: {arm['at_rest']} (max |qd| {arm['max_speed_rad_s']:.2e} rad/s), "
                                       f"within limits: {arm['within_limits']}")
        self.server.log(f"{self.peer}: {why}; {self.summary_text()}{rest}")

    def _brake(self) -> None:
        self.active = False
        self._deadline = float("inf")
        if self.env is not None:
            brake_to_rest(self.env.unwrapped.session.loop)

    # ------------------------------------------------------------------ messages
    def handle(self, msg: dict) -> None:
        kind = M.message_type(msg, self.env is not None)
        getattr(self, f"_on_{kind}")(msg)

    def _on_hello(self, msg: dict) -> None:
        action_mode, want_image = M.parse_hello(msg, self.server.token)
        env = self.server.env_for(action_mode, {})
        self.image_hw = M.image_size(env, want_image)
        self.action_mode, self.want_image, self.env = action_mode, want_image, env
        self.send(M.hello_reply(env, self.server.mode, action_mode, self.image_hw, self.server.watchdog_cycles))

    def _on_reset(self, msg: dict) -> None:
        seed, overrides, options = M.parse_reset(msg)
        # a refused reset leaves the running episode as it was: Servo-v1 checks its options
        # before it touches the arm
        try:
            env = self.server.env_for(self.action_mode, overrides)
        except (PsvsSimError, TypeError, ValueError) as exc:
            raise P.ProtocolError("bad_scenario", str(exc), "scenario") from None
        image_hw = M.image_size(env, self.want_image)
        try:
            obs, info = env.reset(seed=seed, options=options)
        except (PsvsSimError, TypeError, ValueError) as exc:
            raise P.ProtocolError("bad_field", str(exc), "options") from None
        if env is not self.env:
            self._brake()  # the previous scenario's arm
            self.env, self.image_hw = env, image_hw
        self.cycle, self.active, self.dt = 0, True, env.unwrapped.scenario.timing.control_dt
        self.episodes += 1
        self._command, self._held, self._misses_in_row = None, np.zeros(6), 0
        self._reply(obs, None, False, False, info, missed=False, episode={"seed": seed})
        if self.realtime:
            self._deadline = time.monotonic() + self.dt

    def _on_act(self, msg: dict) -> None:
        cycle, action = M.parse_act(msg)
        if not self.active:
            raise P.ProtocolError("out_of_order", "no episode is running: send reset", "type")
        if cycle > self.cycle or (not self.realtime and cycle != self.cycle):
            raise P.ProtocolError("out_of_order", f"act must answer cycle {self.cycle}, got {cycle}", "cycle")
        if not self.realtime:
            self._step(action, missed=False)
        elif cycle < self.cycle:
            self.late_commands += 1  # its deadline has passed; a newer observation is out
        else:
            self._command = action

    def _on_close(self, msg: dict) -> None:
        P.known_fields(msg, ())
        self._brake()
        self.send({"type": "closed", "episodes": self.episodes, "timing": self.timing(),
                   "arm": arm_state(self.env.unwrapped.session.loop)})
        self.drop("closed by the client")

    # ------------------------------------------------------------------ cycles
    def on_time(self) -> None:
        """Realtime: at a deadline, advance with the command in time, the held one or a brake."""
        if not (self.active and self.realtime) or time.monotonic() < self._deadline:
            return
        try:
            self._tick()
        except Exception as exc:  # as on_line: the server outlives it, the arm stops
            self._internal_error(exc)

    def _tick(self) -> None:
        now = time.monotonic()
        self.jitter_s.append(now - self._deadline)
        missed = self._command is None
        if not missed:
            action, self._held, self._misses_in_row = self._command, self._command, 0
        else:
            self.deadline_misses += 1
            self._misses_in_row += 1
            if self._misses_in_row == self.server.watchdog_cycles:
                self.watchdog_trips += 1
            action = M.BRAKE if self._misses_in_row >= self.server.watchdog_cycles else self._held
        self._command = None
        self._deadline += self.dt
        self._step(action, missed)
        now = time.monotonic()
        if now > self._deadline:  # the cycle overran its slot: the client gets a whole cycle from now
            self.overruns += 1
            self._deadline = now + self.dt

    def _step(self, action: np.ndarray, missed: bool) -> None:
        t = time.perf_counter()
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.step_s.append(time.perf_counter() - t)
        self.cycle += 1
        self.cycles += 1
        self._reply(obs, float(reward), bool(terminated), bool(truncated), info, missed)
        if terminated or truncated:
            self._brake()

    def _reply(self, obs, reward, terminated: bool, truncated: bool, info: dict, missed: bool, **extra) -> None:
        if self.realtime:
            extra.update(deadline_missed=missed, watchdog_braking=self._misses_in_row >= self.server.watchdog_cycles)
        self.send(*M.observation_reply(self.env, obs, self.cycle, reward, terminated, truncated, info, self.image_hw,
                                       **extra))

    # ------------------------------------------------------------------ figures
    def timing(self) -> dict:
        return {"mode": self.server.mode, "control_dt_s": self.dt, "cycles": self.cycles,
                "deadline_misses": self.deadline_misses, "late_commands": self.late_commands,
                "watchdog_trips": self.watchdog_trips, "overruns": self.overruns,
                "cycle_jitter_ms": percentiles_ms(self.jitter_s), "step_ms": percentiles_ms(self.step_s)}

    def summary_text(self) -> str:
        text = f"{self.episodes} episode(s), {self.cycles} cycles"
        if self.realtime:
            j = percentiles_ms(self.jitter_s)
            jit = "" if j is None else f", cycle jitter p50 {j['p50']:.2f} ms p99 {j['p99']:.2f} ms"
            text += (f", {self.deadline_misses} deadline misses, {self.late_commands} late commands, "
                     f"{self.watchdog_trips} watchdog trips{jit}")
        return text
