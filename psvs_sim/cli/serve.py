"""``psvs-sim serve``: the robot server; an outside controller drives the simulated arm over
TCP (protocol ``psvs_sim.remote`` v1, docs/remote-protocol.md)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default=None,
                        help="a bundled scenario (psvs-sim scenario list) or a scenario file (default paradigm1_random, "
                             "Servo-v1's)")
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
    from psvs_sim.remote.server import Server

    server = Server(args.scenario, host=args.host, port=args.port, mode=args.mode, token=args.token,
                    watchdog_cycles=args.watchdog_cycles)
    host, port = server.address
    # the port line is for scripts: the one line on stdout, flushed before any client can connect
    print(port, flush=True)
    server.log(f"listening on {host}:{port} ({args.mode}, scenario {server.scenario.name}, cycle "
               f"{server.scenario.timing.control_dt * 1e3:g} ms); Ctrl-C stops")
    server.serve_forever()
    return 0
