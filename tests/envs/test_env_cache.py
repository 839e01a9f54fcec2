"""EnvCache keeps the most recently used envs and closes the others, each exactly once."""

import pytest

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


def test_a_lowered_size_closes_the_oldest_down_to_it_at_the_next_make():
    closed = []
    cache = EnvCache(size=4)
    for name in "abcd":
        cache.get(name, lambda name=name: _Env(name, closed))
    cache.size = 2
    cache.get("a", lambda: _Env("a2", closed))  # kept: no make, so nothing is closed yet
    assert closed == []
    cache.get("e", lambda: _Env("e", closed))  # b, c, d are older than a: two go, one stays with a and e
    assert closed == ["b", "c", "d"]
    cache.close()
    assert sorted(closed) == ["a", "b", "c", "d", "e"]


@pytest.mark.parametrize("size", [0, -1, 2.0, None])
def test_a_size_that_keeps_nothing_is_refused(size):
    with pytest.raises(ValueError, match="size must be an integer >= 1"):
        EnvCache(size)


def test_a_cache_of_one_keeps_the_last_env():
    closed = []
    cache = EnvCache(1)
    cache.get("a", lambda: _Env("a", closed))
    cache.get("b", lambda: _Env("b", closed))
    assert closed == ["a"]
