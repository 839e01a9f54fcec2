"""An outside controller in the loop: the robot server (``psvs-sim serve``), its protocol
``psvs_sim.remote`` v1 (docs/remote-protocol.md), the Python :class:`Client` and the
Gymnasium env ``psvs_sim/Remote-v1`` (:class:`RemoteEnv`) backed by a server, and the
:class:`ControllerPort` that scores a controller client on the caller's own episodes."""

from psvs_sim.remote.client import Client, RemoteError, parse_address
from psvs_sim.remote.env import RemoteEnv
from psvs_sim.remote.protocol import MAX_LINE_BYTES, PROTOCOL, VERSION
from psvs_sim.remote.scoring import ControllerPort
from psvs_sim.remote.server import Server

__all__ = ["Client", "ControllerPort", "RemoteEnv", "RemoteError", "Server", "parse_address", "PROTOCOL", "VERSION", "MAX_LINE_BYTES"]
