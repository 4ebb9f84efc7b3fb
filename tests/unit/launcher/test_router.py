"""``opportune router`` (components/launcher/router.py): where it cannot listen, one line naming the
endpoint and why, exit 1 as ``opportune up`` on a port taken; a free one routes until stopped."""

from __future__ import annotations

import socket
import threading

from opportune.components.cli import main
from opportune.components.exits import EXIT_FAILED, EXIT_OK
from opportune.components.launcher.router import run_router


def test_a_router_on_a_port_taken_says_the_endpoint_and_why_in_one_line(capsys):
    """Zenoh's error came out whole: its Rust source places twice over ("... at /root/.cargo/.../tcp.rs:61.")."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        endpoint = f"tcp/127.0.0.1:{taken.getsockname()[1]}"
        assert main(["router", "--listen", endpoint]) == EXIT_FAILED  # as `up` on a port taken
    err = capsys.readouterr().err
    assert err.startswith(f"error: the router cannot listen on {endpoint}: Address already in use") and err.count("\n") == 1, err
    assert ".rs:" not in err and "Traceback" not in err, err


def test_a_router_on_a_free_port_routes_until_stopped():
    with socket.socket() as s:  # a free port of our own
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    stop, lines = threading.Event(), []

    def out(line: str) -> None:
        lines.append(line)
        stop.set()  # listening: enough

    assert run_router("router", [endpoint], stop, out=out) == EXIT_OK
    assert "listening on " + endpoint in lines[0] and lines[-1] == "router stopped", lines
