"""A peer's log lines on the wire (``data/log``), for the people who watch a deployment.

Each peer publishes its own log lines (its console's, INFO and above by default) on
``data/log``, at most a few a second: a peer that logs faster has the rest counted, and
the next line it sends says how many were left out (``dropped``).  The dashboard shows
them beside the events, the recorder writes them as ``foxglove.Log``; the peer's log file
keeps every line (``opportune logs PEER``).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from .common import Name, Seconds, Text, Wire

LogLevel = Literal["DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL"]
# Where a line comes from: a logger's name (opportune.task), a file of the code
Origin = Annotated[str, msgspec.Meta(max_length=200)]


class LogLine(Wire, frozen=True, kw_only=True):
    peer: Name  # who said it (its name in the deployment)
    level: LogLevel
    message: Text  # the line as the peer's log has it (a traceback after it, cut to fit)
    t_s: Seconds = 0  # mission time (0 before the mission clock runs)
    wall: Annotated[float, msgspec.Meta(ge=0)] = 0.0  # POSIX time it was logged
    logger: Origin = ""  # the logger's name
    file: Origin = ""  # the code's file and line
    line: Annotated[int, msgspec.Meta(ge=0)] = 0
    dropped: Annotated[int, msgspec.Meta(ge=0)] = 0  # lines the rate limit left out since the last one sent
