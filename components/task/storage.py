"""The task layer's save path: nothing is said that is not on disk.

The peer saves the journal before it answers, commands or publishes
(peer.py).  When a save fails (the disk is full, the folder gone or read-only)
nothing of what led to it may be said, and nothing may linger to be said
later: a task refused now must not turn up accepted once the disk has room.
So the core goes back to what the journal holds, :attr:`Storage.on_disk`,
the last save that reached the disk (as a restart would), every change
request of the batch is answered ``rejected`` with ``storage_unavailable``,
and the next save is tried on the next input or, with none, after
``retry_s``: once the disk has room the layer goes on by itself.

The log says it once when saves start failing, then once per ``report_s``
with what was refused meanwhile, and once when a save reaches the disk again:
no traceback, no line per request.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Final

from opportune.schemas.common import Error

from .core import TaskLayer
from .held import Kept
from .journal import Journal, JournalWriteError

log = logging.getLogger("opportune.task")

STORAGE_UNAVAILABLE: Final = "storage_unavailable"


@dataclass
class Outage:
    """Saves failing since ``since`` (monotonic seconds)."""

    since: float
    last_error: str
    failed: int = 0  # saves that did not reach the disk
    refused: int = 0  # change requests answered storage_unavailable
    reported_at: float = 0.0
    reported_failed: int = 0
    reported_refused: int = 0


class Storage:
    """The journal, the last save that reached it, and how saving is going."""

    def __init__(
        self, journal: Journal, on_disk: Kept | None, *, retry_s: float = 1.0, report_s: float = 30.0
    ) -> None:
        self.journal = journal
        self.on_disk = on_disk  # None: nothing saved yet (an empty pool)
        self.retry_s = retry_s
        self.report_s = report_s
        self.outage: Outage | None = None
        self.next_try = 0.0

    @property
    def down(self) -> bool:
        return self.outage is not None

    def retry_due(self) -> bool:
        """While saves fail, a tick with nothing new tries again only this often."""
        return self.outage is None or time.monotonic() >= self.next_try

    def save(self, saved: Kept) -> str | None:
        """Save; on success ``saved`` is what is on disk.  A failure is returned
        (what went wrong), not raised."""
        try:
            written = self.journal.save(saved)
        except JournalWriteError as exc:
            # Only the text: an exception's traceback holds the callers' frames, and
            # with them the queries being answered, whose replies Zenoh sends on
            # when the last reference goes (after a garbage collection, seconds later).
            failure = str(exc)
            self._failed(failure)
            return failure
        self.on_disk = saved
        if self.outage is not None and written:  # a save with nothing to write proves nothing
            o, self.outage = self.outage, None
            log.warning(
                "journal %s saved again after %.1f s: %d saves had failed, %d requests were refused (%s)",
                self.journal.path, time.monotonic() - o.since, o.failed, o.refused, STORAGE_UNAVAILABLE,
            )  # fmt: skip
        return None

    def rolled_back(self, fresh: TaskLayer, before: TaskLayer, now: int) -> TaskLayer:
        """``fresh`` holding what is on disk, as a restarted task layer would, with the
        peers' presence as ``before`` last knew it (those are facts, not changes
        to keep): the core the failed save leaves."""
        fresh.restore(self.on_disk if self.on_disk is not None else fresh.saved(), now)
        fresh.on_scheduler(before.pool.seen.scheduler_present, now)
        fresh.on_robot(before.pool.seen.robot_present, now)
        fresh.pool.out.notes.clear()  # "restored ..." at every failed save would flood the log
        return fresh

    def refused(self, count: int) -> None:
        if self.outage is not None:
            self.outage.refused += count

    def error(self, failure: str) -> Error:
        """What a refused request is told."""
        return Error(
            code=STORAGE_UNAVAILABLE,
            detail=f"the task layer cannot save its pool, so it changed nothing: {failure}; try again later",
            where=str(self.journal.path),
        )

    def _failed(self, exc: str) -> None:
        now = time.monotonic()
        self.next_try = now + self.retry_s
        o = self.outage
        if o is None:
            self.outage = Outage(since=now, last_error=exc, failed=1, reported_at=now, reported_failed=1)
            log.error(
                "cannot save the journal: %s; until a save reaches the disk, every change request is "
                "refused (%s), nothing is said or commanded, and a save is tried again every %.0f s",
                exc, STORAGE_UNAVAILABLE, self.retry_s,
            )  # fmt: skip
            return
        o.failed += 1
        o.last_error = exc
        if now - o.reported_at >= self.report_s:
            log.error(
                "journal still not saved after %.0f s: %d saves failed and %d requests refused in the last %.0f s (%s)",
                now - o.since, o.failed - o.reported_failed, o.refused - o.reported_refused,
                now - o.reported_at, exc,
            )  # fmt: skip
            o.reported_at, o.reported_failed, o.reported_refused = now, o.failed, o.refused
