"""``psvs-sim serve``: the robot server; an outside controller drives the simulated arm over
TCP (protocol ``psvs_sim.remote`` v1, docs/remote-protocol.md). With ``--suite`` it plays a
suite's episodes for whoever connects and scores them: ``psvs-sim evaluate`` with the one
controller ``tcp://HOST:PORT`` (:func:`psvs_sim.cli.evaluate.score`)."""

from __future__ import annotations

import argparse

from psvs_sim.cli.evaluate import score
from psvs_sim.errors import InvalidInputError
from psvs_sim.evaluation.ports import RemoteControllers
from psvs_sim.remote.server import Server


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default=None,
                        help="a bundled scenario (psvs-sim scenario list) or a scenario file (default paradigm1_random, "
                             "Servo-v1's)")
    parser.add_argument("--suite", default=None,
                        help="play this suite's episodes (as psvs-sim evaluate --suite) for whoever connects, "
                             "in lockstep, and score them into --out; the server then exits")
    parser.add_argument("--out", default=None, help="with --suite: the output folder, as psvs-sim evaluate's")
    parser.add_argument("--episodes", type=int, default=None,
                        help="with --suite: seeded episodes per variation (default: the suite's)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1; any other needs --token)")
    parser.add_argument("--port", type=int, default=0, help="TCP port (default 0: a free port, printed on stdout)")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep: one control cycle per act; realtime: one cycle per control_dt of wall time, "
                             "with deadlines and a watchdog")
    parser.add_argument("--token", default=None, help="a secret every client's hello must give")
    parser.add_argument("--watchdog-cycles", type=int, default=3,
                        help="realtime: missed deadlines in a row after which the arm brakes (default 3)")


def run(args) -> int:
    if args.suite is not None or args.out is not None or args.episodes is not None:
        return _serve_suite(args)

    server = Server(args.scenario, host=args.host, port=args.port, mode=args.mode, token=args.token,
                    watchdog_cycles=args.watchdog_cycles)
    host, port = server.address
    # the port line is for scripts: the one line on stdout, flushed before any client can connect
    print(port, flush=True)
    server.log(f"listening on {host}:{port} ({args.mode}, scenario {server.scenario.name}, cycle "
               f"{server.scenario.timing.control_dt * 1e3:g} ms); Ctrl-C stops")
    server.serve_forever()
    return 0


def _serve_suite(args) -> int:
    if args.suite is None or args.out is None:
        raise InvalidInputError("--suite and --out go together (and --episodes needs them)")
    if args.scenario is not None:
        raise InvalidInputError("--scenario: with --suite the suite's variations are the scenarios; drop one")
    if args.mode != "lockstep":
        raise InvalidInputError("--mode realtime: a suite is played in lockstep (its episodes are scored as "
                                "psvs-sim evaluate's); drop --mode")
    host = f"[{args.host}]" if ":" in args.host else args.host
    # the port line is for scripts, as without --suite: the one line on stdout, before the controller can connect
    remote = RemoteControllers(token=args.token, announce=lambda address: print(address[1], flush=True))
    return score(args, [f"tcp://{host}:{args.port}"], remote, episodes=args.episodes)
