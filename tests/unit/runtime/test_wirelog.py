"""A peer's log lines for data/log (components/runtime/wirelog.py): kept from any thread,
taken by the main loop, a few a second at most, the rest counted and said."""

from __future__ import annotations

import logging

from opportune.components.runtime.wirelog import WireLog
from opportune.schemas.codec import decode, encode
from opportune.schemas.logs import LogLine


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _logger(handler: WireLog, name: str = "opportune.task") -> logging.Logger:
    log = logging.getLogger(name)
    log.handlers[:] = [handler]
    log.setLevel(logging.DEBUG)
    log.propagate = False
    return log


def test_a_line_goes_on_the_wire_with_its_peer_level_origin_and_mission_time():
    handler = WireLog("task", lambda: 420, clock=Clock())
    log = _logger(handler)
    log.info("accepted %s", "t1-GoTo")
    log.debug("not at INFO")  # below the handler's level
    try:
        raise ValueError("boom")
    except ValueError:
        log.exception("handling failed")
    first, second = handler.take()
    assert (first.peer, first.level, first.message, first.t_s, first.logger) == (
        "task", "INFO", "accepted t1-GoTo", 420, "opportune.task")
    assert first.file == "test_wirelog.py" and first.line > 0 and first.dropped == 0
    assert second.level == "ERROR" and "ValueError: boom" in second.message  # the traceback with it
    assert decode(encode(second), LogLine) == second  # what goes on the wire decodes strictly
    assert handler.take() == []  # taken once


def test_beyond_the_rate_lines_are_left_out_counted_and_said():
    clock = Clock()
    handler = WireLog("subtask", lambda: 0, rate=2.0, burst=3, clock=clock)
    log = _logger(handler, "opportune.subtask")
    for k in range(10):
        log.warning("line %d", k)
    assert [line.message for line in handler.take()] == ["line 0", "line 1", "line 2"]  # the burst
    clock.t += 0.5  # one token back: the next line says how many were left out before it
    log.warning("after")
    (after,) = handler.take()
    assert (after.message, after.dropped) == ("after", 7)
    for _ in range(5):
        log.warning("flood")  # none passes: the bucket is empty
    clock.t += 1.0  # nothing else comes: a line of its own says so once a token is back
    (said,) = handler.take()
    assert said.level == "WARNING" and said.dropped == 5 and said.message.startswith("5 log lines left out")
    assert handler.dropped_total == 12


def test_zenohs_own_lines_and_lines_logged_while_publishing_stay_off_the_wire():
    handler = WireLog("user", lambda: 0, clock=Clock())
    _logger(handler, "zenoh.net").warning("a link closed")
    log = _logger(handler, "opportune.user")
    log.info("one")
    sent: list[LogLine] = []

    def put(line: LogLine) -> None:
        log.info("logged while publishing")  # would feed itself
        sent.append(line)

    handler.publish(put)
    assert [line.message for line in sent] == ["one"] and handler.take() == [] and handler.sent == 1
