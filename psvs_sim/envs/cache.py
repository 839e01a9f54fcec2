"""Built environments kept for reuse: making a Servo-v1 env (the MuJoCo model, its renderers,
perception) costs far more than resetting one, and a reset with a seed restores everything an
episode depends on."""

from __future__ import annotations

from collections import OrderedDict

from psvs_sim.errors import InvalidInputError


class EnvCache:
    """At most ``size`` envs by key, the least recently used closed when one more is made (or
    when ``size`` was lowered since)."""

    def __init__(self, size: int):
        if not (isinstance(size, int) and size >= 1):
            raise InvalidInputError(f"EnvCache keeps at least one env: size must be an integer >= 1, got {size!r}")
        self.size = size
        self._envs: OrderedDict = OrderedDict()

    def get(self, key, make):
        """The env kept under ``key``, or the one ``make()`` builds, kept under it."""
        env = self._envs.pop(key, None)
        if env is None:
            env = make()
            while len(self._envs) >= self.size:
                self._envs.popitem(last=False)[1].close()
        self._envs[key] = env
        return env

    def close(self) -> None:
        """Close every kept env."""
        while self._envs:
            self._envs.popitem()[1].close()
