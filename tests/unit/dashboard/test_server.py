"""The dashboard's web server (components/dashboard/server.py) where it cannot listen: the address
and the system's reason, once each (errors.cannot_listen, as ``foxglove --listen``)."""

from __future__ import annotations

import socket

import pytest

from opportune.components.errors import ListenError

pytest.importorskip("litestar", reason="pip install 'opportune[dashboard]'")


def test_a_port_taken_says_the_address_once_and_the_reason():
    """The detail was "... 127.0.0.1:P: Address already in use (while attempting to bind on address
    ('127.0.0.1', P))": Python's socket.create_server says the address again, in its own form."""
    from litestar import Litestar

    from opportune.components.dashboard.server import WebServer

    with socket.socket() as taken:  # a port of our own, kept bound
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ListenError) as refused:
            WebServer(Litestar([]), "127.0.0.1", port)
    (error,) = refused.value.errors
    assert (error.code, error.where) == ("http_port", "--http")
    assert error.detail == f"cannot listen on 127.0.0.1:{port}: Address already in use", error.detail
