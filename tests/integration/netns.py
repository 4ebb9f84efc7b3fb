"""Hosts on one machine: a network namespace each, joined by veth pairs to a
router namespace, for the multi-host test (tests/integration/test_multihost.py).

Each host ``h`` gets the namespace ``<tag>-h`` with loopback up and one
interface ``eth0`` at ``10.77.0.<n>/24``; its other end sits in the router's
namespace ``<tag>-router`` on a bridge at ``10.77.0.1``.  Hosts listen on
loopback only, so everything between hosts goes through the router, as over
a real network.  The tag is unique per run, so runs in parallel do not meet,
and :func:`network` removes every namespace it made, even on failure.
Cutting a host's link is ``ip link set eth0 down`` inside its namespace.

Needs root (CAP_NET_ADMIN) and iproute2: :func:`why_not` says what is missing.
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field

SUBNET = "10.77.0"
ROUTER_ADDRESS = f"{SUBNET}.1"


def _ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")


def why_not() -> str | None:
    """Why network namespaces cannot be made here (None: they can)."""
    if shutil.which("ip") is None:
        return "needs the ip command (iproute2)"
    if os.geteuid() != 0:
        return "needs root to create network namespaces (ip netns add)"
    probe = f"opprobe-{secrets.token_hex(4)}"
    try:
        _ip("netns", "add", probe)
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        return f"cannot create a network namespace: {exc}"
    with suppress(RuntimeError):
        _ip("netns", "del", probe)
    return None


@dataclass
class Network:
    tag: str
    hosts: dict[str, str] = field(default_factory=dict)  # host -> its address
    made: list[str] = field(default_factory=list)  # namespaces, in creation order

    def namespace(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def run_in(self, host: str) -> list[str]:
        """The command prefix that runs a program on ``host`` (``router`` included)."""
        return ["ip", "netns", "exec", self.namespace(host)]

    def cut(self, host: str) -> None:
        _ip("-n", self.namespace(host), "link", "set", "eth0", "down")

    def restore(self, host: str) -> None:
        _ip("-n", self.namespace(host), "link", "set", "eth0", "up")

    def _add(self, name: str) -> None:
        _ip("netns", "add", name)
        self.made.append(name)
        _ip("-n", name, "link", "set", "lo", "up")

    def remove(self) -> None:
        for name in reversed(self.made):  # deleting a namespace deletes its veth ends too
            with suppress(RuntimeError, subprocess.TimeoutExpired):
                _ip("netns", "del", name)
        self.made.clear()


@contextmanager
def network(hosts: list[str]) -> Iterator[Network]:
    """A router namespace and one namespace per host, removed afterwards."""
    net = Network(tag=f"op{secrets.token_hex(3)}")
    try:
        router = net.namespace("router")
        net._add(router)
        _ip("-n", router, "link", "add", "br0", "type", "bridge")
        _ip("-n", router, "addr", "add", f"{ROUTER_ADDRESS}/24", "dev", "br0")
        _ip("-n", router, "link", "set", "br0", "up")
        for n, host in enumerate(hosts, start=2):
            ns = net.namespace(host)
            net._add(ns)
            end = f"v{n}"  # the router's end of this host's link
            _ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", end, "netns", router)
            _ip("-n", router, "link", "set", end, "master", "br0", "up")
            address = f"{SUBNET}.{n}"
            _ip("-n", ns, "addr", "add", f"{address}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            net.hosts[host] = address
        yield net
    finally:
        net.remove()
