"""EnvCache keeps the most recently used envs and closes the others, each exactly once."""

from psvs_sim.envs.cache import EnvCache


class _Env:
    def __init__(self, name, closed):
        self.name, self._closed = name, closed

    def close(self):
        self._closed.append(self.name)


def test_the_least_recently_used_env_is_closed_when_one_more_is_made():
    closed, made = [], []

    def maker(name):
        def make():
            made.append(name)
            return _Env(name, closed)
        return make

    cache = EnvCache(size=2)
    a = cache.get("a", maker("a"))
    cache.get("b", maker("b"))
    assert cache.get("a", maker("a")) is a  # kept: not made again, and now the most recent
    cache.get("c", maker("c"))  # one too many: "b" was used longest ago
    assert made == ["a", "b", "c"] and closed == ["b"]
    cache.get("b", maker("b"))
    assert made == ["a", "b", "c", "b"] and closed == ["b", "a"]
    cache.close()
    assert sorted(closed) == ["a", "b", "b", "c"]
    cache.close()  # nothing left to close twice
    assert len(closed) == 4
