"""Who may connect: the loopback by default; any other host only with a token, compared in
constant time; the command line refuses before it listens."""

import hmac

import pytest
from conftest import Raw, address, connect, running

from psvs_sim.cli import main
from psvs_sim.errors import InvalidInputError
from psvs_sim.remote import Client, RemoteError, Server
from psvs_sim.remote.server import is_loopback


@pytest.mark.parametrize("host, loopback", [("127.0.0.1", True), ("127.0.0.2", True), ("::1", True),
                                            ("localhost", True), ("0.0.0.0", False), ("192.168.1.7", False),
                                            ("::", False), ("example.org", False)])
def test_loopback_hosts(host, loopback):
    assert is_loopback(host) is loopback


def test_another_host_needs_a_token():
    with pytest.raises(InvalidInputError, match="--token"):
        Server("paradigm1", host="0.0.0.0")


def test_the_command_refuses_another_host_without_a_token_in_one_line(capsys):
    assert main(["serve", "--host", "0.0.0.0"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().splitlines() == [
        "psvs-sim serve: error: --host 0.0.0.0 is not the loopback: serving it needs --token"]


def test_a_token_is_checked_in_constant_time(monkeypatch):
    compared = []
    real = hmac.compare_digest

    def spy(a, b):
        compared.append((a, b))
        return real(a, b)

    monkeypatch.setattr(hmac, "compare_digest", spy)
    with running(Server("paradigm1", host="0.0.0.0", token="s3cret")) as server:
        raw = Raw(server)
        reply = raw.hello(token="s3creT")
        assert (reply["code"], reply["field"]) == ("unauthorized", "token")
        assert raw.file.readline() == b""  # and the connection is closed
        raw.close()
        with pytest.raises(RemoteError) as err:
            Client(address(server))  # no token at all
        assert err.value.code == "unauthorized"
        assert connect(server, token="s3cret").reset(seed=0)["cycle"] == 0
    assert (b"s3creT", b"s3cret") in compared and (b"s3cret", b"s3cret") in compared
