"""A peer's log lines onto the wire (``data/log``), a few a second at most.

:class:`WireLog` is a logging handler beside the console's: it only keeps each line
(any thread may log, a Zenoh callback too, so no Zenoh call is made there), and the
peer's main loop publishes what it kept on every tick (:meth:`WireLog.take`).

The rate is limited where the lines are made, by a token bucket: ``rate`` lines a
second, ``burst`` at once.  A line that finds no token is not kept but counted, and
the next line sent says how many were left out (``dropped``); when nothing else comes,
a line of its own says so, once the bucket has a token again.  The peer's log file
and console keep every line (``opportune logs PEER``): the wire's are for watching.

Lines from Zenoh's own loggers are left out (they would speak of the publishing
itself), and so are lines logged while publishing.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from opportune.schemas.logs import LogLevel, LogLine

TEXT_MAX = 2000  # schemas.common.Text
LEVELS: dict[int, LogLevel] = {
    logging.DEBUG: "DEBUG",
    logging.INFO: "INFO",
    logging.WARNING: "WARNING",
    logging.ERROR: "ERROR",
    logging.CRITICAL: "CRITICAL",
}
_FORMAT = logging.Formatter()  # for a traceback's text


def level_name(levelno: int) -> LogLevel:
    """The wire's level of a logging level (a custom one falls to the level below it)."""
    for number in sorted(LEVELS, reverse=True):
        if levelno >= number:
            return LEVELS[number]
    return "DEBUG"


class WireLog(logging.Handler):
    def __init__(
        self,
        peer: str,
        mission_s: Callable[[], int],
        *,
        level: int = logging.INFO,
        rate: float = 5.0,
        burst: int = 20,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(level)
        self.peer = peer
        self.mission_s = mission_s
        self.rate, self.burst = rate, burst
        self.clock = clock
        self._tokens = float(burst)
        self._filled_at = clock()
        self._kept: deque[LogLine] = deque()
        self._dropped = 0  # left out since the last line kept
        self._last_drop = 0.0
        self._guard = threading.Lock()
        self._publishing = threading.local()
        self.sent = 0
        self.dropped_total = 0

    # -- any thread -------------------------------------------------------------
    def emit(self, record: logging.LogRecord) -> None:
        if record.name.startswith("zenoh") or getattr(self._publishing, "on", False):
            return
        try:
            message = record.getMessage()
            if record.exc_info:
                message += "\n" + _FORMAT.formatException(record.exc_info)
        except Exception:  # a bad format string: said as the logging module would not
            message = str(record.msg)
        with self._guard:
            if not self._admit():
                self._dropped += 1
                self.dropped_total += 1
                self._last_drop = self.clock()
                return
            self._kept.append(self._line(record.levelno, message, record.name, record.filename, record.lineno,
                                         record.created))  # fmt: skip

    def _admit(self) -> bool:
        now = self.clock()
        self._tokens = min(float(self.burst), self._tokens + (now - self._filled_at) * self.rate)
        self._filled_at = now
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True

    def _line(self, levelno: int, message: str, logger: str, file: str, line: int, wall: float) -> LogLine:
        dropped, self._dropped = self._dropped, 0
        if len(message) > TEXT_MAX:
            message = message[: TEXT_MAX - 1] + "…"
        return LogLine(peer=self.peer, level=level_name(levelno), message=message, t_s=max(0, self.mission_s()),
                       wall=wall, logger=logger[:200], file=file[:200], line=max(0, line), dropped=dropped)  # fmt: skip

    # -- the main loop ----------------------------------------------------------
    def take(self) -> list[LogLine]:
        """The lines kept since the last take; a line of its own for those left out when no
        other line came to say so (once the bucket lets one through)."""
        with self._guard:
            if self._dropped and not self._kept and self.clock() - self._last_drop >= 1.0 and self._admit():
                n = self._dropped
                self._kept.append(self._line(logging.WARNING, f"{n} log line{'s' if n != 1 else ''} left out "
                                             f"here (more than {self.rate:g} a second)", "opportune.wirelog",
                                             "", 0, time.time()))  # fmt: skip (its dropped field is n too)
            kept, self._kept = list(self._kept), deque()
        return kept

    def publish(self, put: Callable[[LogLine], Any]) -> None:
        """Publish what was kept with ``put``; what is logged meanwhile is not taken up."""
        lines = self.take()
        if not lines:
            return
        self._publishing.on = True
        try:
            for line in lines:
                put(line)
                self.sent += 1
        finally:
            self._publishing.on = False
