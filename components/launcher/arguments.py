"""The command line's checked values (argparse types): a bad one is said by argparse, naming the
option (exit 2), before anything is looked for or started.  Only argparse, re and the name rule
(schemas/names.py, which imports nothing) here: every command's parser imports this, the client
commands' too (their start-up is their answer's time)."""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable

from opportune.schemas.names import CHUNK_WHOLE, CHUNK_WORDS

__all__ = ["count", "host_port", "port_number", "positive_seconds", "robot_name", "zenoh_endpoint",
           "zenoh_listen_endpoint"]


def positive_seconds(text: str) -> float:
    """An option's number that must be above 0 (``--speed``, ``--limit``): argparse says which and why."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):  # 0 read as "the file's", a negative froze or ran the clock back
        raise argparse.ArgumentTypeError(f"{text!r}: give a number above 0")
    return value


def port_number(text: str) -> int:
    """``--port``: 0 (a free one) to 65535."""
    if not re.fullmatch(r"\d{1,5}", text) or int(text) > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port: 0 (a free one) to 65535")
    return int(text)


def robot_name(text: str) -> str:
    """``--robot``: one chunk of every key of the robot (opportune/<robot>/...)."""
    if not re.fullmatch(CHUNK_WHOLE, text):
        raise argparse.ArgumentTypeError(f"{text[:80]!r} is not a robot name: {CHUNK_WORDS}")
    return text


def count(least: int) -> Callable[[str], int]:
    """A whole number of at least ``least`` (``--frames`` 1, ``--lines`` 0, ``--attempts`` 1)."""

    def read(text: str) -> int:
        if not re.fullmatch(r"\d{1,9}", text.strip()) or int(text) < least:
            raise argparse.ArgumentTypeError(f"{text!r}: give a whole number of {least} or more")
        return int(text)

    read.__name__ = f"count_from_{least}"  # argparse names the type in some messages
    return read


def host_port(text: str) -> str:
    """``HOST:PORT`` to listen on (``127.0.0.1:8765``; port 0 a free one)."""
    host, colon, port = text.rpartition(":")
    if not colon or not re.fullmatch(r"\d{1,5}", port) or int(port) > 65535:
        raise argparse.ArgumentTypeError(f"{text[:80]!r} is not HOST:PORT (127.0.0.1:8765; port 0 a free one)")
    return text


# The link protocols this build of Zenoh listens and connects on (unixpipe, serial and vsock are
# not in zenoh-python's wheel: "Unicast not supported"); unixsock-stream's address is a path.
ZENOH_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream")


def zenoh_endpoint(text: str) -> str:
    """``--listen``, ``--connect``: a Zenoh endpoint, ``PROTOCOL/ADDRESS[?METADATA][#CONFIG]`` (Zenoh's
    form: the address ends at the first ``?`` or ``#``), the address ``HOST:PORT`` with a port of 1 to
    65535 (``tcp/127.0.0.1:7447``, ``tcp/[::1]:7447``, ``tcp/localhost:7447#iface=lo``), or a path
    for ``unixsock-stream``. The endpoint as given: Zenoh reads it."""
    return _endpoint(text, lowest_port=1)


def zenoh_listen_endpoint(text: str) -> str:
    """A ``--listen`` whose port may be 0, a free one (``replay --listen``: whoever connects is told
    where; a router's port must be known beforehand, so ``router --listen`` takes
    :func:`zenoh_endpoint`)."""
    return _endpoint(text, lowest_port=0)


def _endpoint(text: str, lowest_port: int) -> str:
    shown = repr(text[:80])
    protocol, slash, rest = text.partition("/")
    if not slash:
        raise argparse.ArgumentTypeError(f"{shown} is not a Zenoh endpoint: PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447")
    if protocol not in ZENOH_PROTOCOLS:
        raise argparse.ArgumentTypeError(f"{shown}: protocol {protocol[:20]!r} is not one of {', '.join(ZENOH_PROTOCOLS)}")
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    if protocol == "unixsock-stream":
        if not address:
            raise argparse.ArgumentTypeError(f"{shown}: give the socket's path, unixsock-stream/PATH")
        return text
    host, colon, port = address.rpartition(":")
    if not colon or not host or host == "[]" or (host.startswith("[") and not host.endswith("]")):  # tcp/[::1]
        raise argparse.ArgumentTypeError(f"{shown}: give HOST:PORT after {protocol}/, e.g. {protocol}/127.0.0.1:7447")
    if not re.fullmatch(r"\d{1,9}", port) or not lowest_port <= int(port) <= 65535:
        free = " (0 a free one)" if lowest_port == 0 else ""
        raise argparse.ArgumentTypeError(f"{shown}: port {port[:20]!r} is not {lowest_port} to 65535{free}")
    return text
