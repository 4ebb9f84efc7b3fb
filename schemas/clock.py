"""The mission clock and the building's day, as a launcher tells them (``srv/clock``).

Every launcher answers ``srv/clock`` in each namespace of its deployment with
the mission clock (epoch, speed) and the building's day (its time zone and
the moment mission time 0 stands for), so that a client anywhere (a command
line on another host, a dashboard, ``observe``) says times of day as the
deployment does, with no state file of the machine that started it.

A deployment spread over hosts has one launcher per host and one mission
clock: the clock's owner (a host of the deployment file) picks the epoch once
every peer of every host is ready, and answers it on ``srv/clock``; the other
launchers ask until it comes, give it to their own peers, and answer it too,
so that a host whose launcher starts again mid-mission (the owner's as well)
goes on with the running clock.

Hosts' wall clocks may differ: the answer carries the owner's wall time when
it answered, so the asker can estimate the offset between the two clocks
from the round trip (as NTP does) and move the epoch onto its own clock.
"""

from __future__ import annotations

from typing import Annotated

import msgspec

from .common import Name, Wire

# An IANA time zone's name (Europe/Madrid, America/Argentina/Buenos_Aires, Etc/GMT+3, UTC)
Zone = Annotated[str, msgspec.Meta(max_length=64, pattern=r"^[A-Za-z0-9_+\-/]*$(?!\n)")]


class ClockStart(Wire, frozen=True, kw_only=True, omit_defaults=True):
    epoch: Annotated[float, msgspec.Meta(gt=0)]  # wall time (seconds since 1970) of mission time 0
    speed: Annotated[float, msgspec.Meta(gt=0, le=100_000)]  # mission seconds per real second
    host: Name  # the host whose launcher answered (the owner's, or any that has the clock)
    answered_at: Annotated[float, msgspec.Meta(gt=0)]  # the owner's wall time when it answered
    # The building's day (docs/architecture.md, "Times of day"): mission time t is the time of
    # day origin + t in this IANA time zone.  Left out by a launcher older than them; "" and 0
    # then, and a client says mission times only.
    timezone: Zone = ""
    origin: Annotated[float, msgspec.Meta(ge=0)] = 0.0  # POSIX time that mission time 0 stands for
    stated: bool = False  # the origin is the deployment file's mission_start (not the epoch)


class GetClock(Wire, frozen=True, kw_only=True, tag="clock"):
    """Asks for the mission clock and the building's day (srv/clock): a launcher of another
    host asks the clock's owner; a client asks any launcher of the deployment."""
