"""``opportune foxglove --listen`` where it cannot listen (components/foxglove/front.py): one line
naming the address and the system's reason, exit 2 as ``dashboard --http`` (errors.cannot_listen)."""

from __future__ import annotations

import socket

import pytest

from opportune.components.cli import main
from opportune.components.exits import EXIT_FAILED

pytest.importorskip("foxglove", reason="foxglove-sdk: pip install 'opportune[dashboard]'")
pytest.importorskip("websockets", reason="pip install 'opportune[dashboard]'")


def test_foxglove_on_a_port_taken_says_the_address_and_why_in_one_line(capsys):
    """It said "error: a file: error while attempting to bind on address ('127.0.0.1', P): address
    already in use": the command line's handler of files that cannot be written took it for one."""
    with socket.socket() as taken:  # a port of our own, kept bound while foxglove tries it
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        # nothing to connect to is needed: the front listens before the session opens
        assert main(["foxglove", "--listen", f"127.0.0.1:{port}", "--connect", "tcp/127.0.0.1:1"]) == EXIT_FAILED
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("INFO ")]
    assert err == [f"error: --listen: cannot listen on 127.0.0.1:{port}: Address already in use [http_port]"], err


def test_foxglove_listens_on_an_ipv6_address_in_brackets(capsys):
    """``--listen [::1]:P`` (the form --help's HOST:PORT takes for IPv6, as ``dashboard --http``) was
    looked up as the host name "[::1]": "error: a file: Name or service not known"."""
    if not socket.has_ipv6:
        pytest.skip("no IPv6 here")
    with socket.socket(socket.AF_INET6) as taken:
        try:
            taken.bind(("::1", 0))
        except OSError:
            pytest.skip("no ::1 here")
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["foxglove", "--listen", f"[::1]:{port}", "--connect", "tcp/127.0.0.1:1"]) == EXIT_FAILED
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("INFO ")]
    assert err == [f"error: --listen: cannot listen on [::1]:{port}: Address already in use [http_port]"], err
