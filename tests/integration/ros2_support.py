"""What the ROS 2 tests share: a DDS domain of each test's own, the test deployment
with per-test settings, and the multicast groups a network namespace has joined.

Every test sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID``
that no other test on this machine holds at the time (a lock file per domain, so
parallel runs, of this suite or another engineer's, never meet on DDS)."""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec

from opportune.components.launcher.deployment import Deployment, load_deployment
from tests.conftest import ROOT

SIM = ROOT / "tests" / "fixtures" / "ros2-sim.toml"
LOCKS = Path(tempfile.gettempdir()) / "opportune-ros-domains"
DOMAINS = range(40, 101)  # clear of 0 (everyone's default) and of the low ids people pick by hand


@contextlib.contextmanager
def ros_domain() -> Iterator[int]:
    """A ROS_DOMAIN_ID nobody else on this machine uses meanwhile, held until the block ends."""
    LOCKS.mkdir(exist_ok=True)
    for domain in DOMAINS:
        handle = open(LOCKS / f"{domain}.lock", "w")  # noqa: SIM115 (held open: the lock lives as long as it)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError(f"every ROS domain in {DOMAINS} is held by another test")


def quick_visits(folder: Path) -> Path:
    """deploy/catalog.toml with the GoTo's visit 3 s long instead of 60, written into ``folder``.

    A real robot runs at speed 1, so on it the built-in GoTo's minute in the room would be a
    minute of a test's wall time, and it proves nothing the three seconds do not."""
    built_in = 'type = "Visit", start = "{room}", end = "{room}", operation_s = 60'
    text = (ROOT / "deploy" / "catalog.toml").read_text()
    assert text.count(built_in) == 1, "the built-in GoTo changed: change quick_visits"
    path = folder / "catalog-quick-visits.toml"
    path.write_text(text.replace(built_in, built_in.replace("operation_s = 60", "operation_s = 3")))
    return path


def sim_deployment(**configs: dict[str, Any]) -> Deployment:
    """tests/fixtures/ros2-sim.toml with settings laid over some peers' configs (by peer name)."""
    d = load_deployment(SIM)
    peers = [msgspec.structs.replace(p, config={**p.config, **configs.get(p.name, {})}) for p in d.file.peers]
    return msgspec.structs.replace(d, file=msgspec.structs.replace(d.file, peers=peers))


# Groups the kernel joins on every interface by itself: IPv4 all-hosts 224.0.0.1; IPv6
# all-nodes ff01::1, ff02::1 and the solicited-node groups ff02::1:ffXX:XXXX.
KERNEL_V4 = {"224.0.0.1"}


def joined_groups(pid: int) -> list[tuple[str, str]]:
    """Every multicast group joined in the network namespace of ``pid``, as (interface, group),
    read from /proc/<pid>/net/igmp and igmp6."""
    groups: list[tuple[str, str]] = []
    device = ""
    for line in Path(f"/proc/{pid}/net/igmp").read_text().splitlines()[1:]:
        if not line.startswith(("\t", " ")):
            device = line.split()[1].rstrip(":")
            continue
        raw = line.split()[0]
        octets = bytes.fromhex(raw)[::-1]  # the kernel prints the address as a little-endian word
        groups.append((device, ".".join(str(b) for b in octets)))
    v6 = Path(f"/proc/{pid}/net/igmp6")
    if v6.exists():
        for line in v6.read_text().splitlines():
            fields = line.split()
            if len(fields) >= 3:
                addr = fields[2]
                groups.append((fields[1], ":".join(addr[k : k + 4] for k in range(0, 32, 4))))
    return groups


def beyond_loopback(pid: int) -> list[tuple[str, str]]:
    """The groups joined on an interface other than loopback that the kernel does not join itself."""
    out = []
    for device, group in joined_groups(pid):
        if device == "lo":
            continue
        if group in KERNEL_V4 or group.startswith("ff02:0000:0000:0000:0000:0001:ff"):
            continue
        if group in ("ff01:0000:0000:0000:0000:0000:0000:0001", "ff02:0000:0000:0000:0000:0000:0000:0001"):
            continue
        out.append((device, group))
    return out


def dds_environment(domain: int) -> dict[str, str]:
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
