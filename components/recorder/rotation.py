"""The files of one recording, kept within its bounds (:mod:`.bounds` decides, this does).

:class:`Rotation` stands where a :class:`~.writer.RecordingFile` stands for
the writer thread (``add``, ``metadata``, ``flush``, ``close``): it writes the
current file and, at each flush (at least every ``flush_s``), splits it by
size or duration, applies the retention rule (also when it starts, so a
robot restarted every day does not pile up files) and watches the free
space.  Below the floor it finishes the file and writes nothing (the
messages are counted, not kept) until there is room again; then it starts
the next file by itself.  Each stop and start is said once through ``say``
(the peer logs it and publishes it on ``data/events``).

Every file carries the recording's ``opportune`` and ``clock`` metadata and
a ``part`` record (its number, why the previous one ended): each reads on its
own, and the first one may have been deleted by retention.
"""

from __future__ import annotations

import errno
import logging
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from .bounds import Floor, Kept, Limits, expired, name_of, part_path, series_of, split_due
from .writer import CHUNK_BYTES, RecordingFile

log = logging.getLogger("opportune.recorder")

SPACE_EVERY_S = 1.0  # how often the free space is looked at (a statvfs: cheap)
RETAIN_EVERY_S = 60.0  # how often retention by age is applied between splits

Change = Literal["stop", "start", "split", "deleted"]  # what the files did
Say = Callable[[Change, str], None]  # the change, and what happened


def free_bytes(folder: Path) -> int:
    return shutil.disk_usage(folder).free


class Rotation:
    """One recording as files: ``first``, then ``first``'s ``.002.mcap``, ``.003.mcap``..."""

    def __init__(
        self,
        first: Path,
        metadata: dict[str, str],
        limits: Limits | None = None,
        *,
        chunk_bytes: int = CHUNK_BYTES,
        say: Say | None = None,
        free: Callable[[Path], int] = free_bytes,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
    ) -> None:
        self.first = first
        self.limits = limits or Limits()
        self.chunk_bytes = chunk_bytes
        self.say = say or (lambda kind, text: None)
        self._free, self._clock, self._wall = free, clock, wall
        self.repeated: dict[str, dict[str, str]] = {"opportune": dict(metadata)}  # in every file
        self.floor = Floor.of(self.limits, chunk_bytes)
        self.part = 0
        self.files: list[Path] = []  # every file this recording wrote, in order
        self.deleted: list[Path] = []  # files retention deleted (this recording's or older ones')
        self.messages = 0  # written, every file
        self.dropped = 0  # not written: below the floor, or the disk full
        self.file: RecordingFile | None = None
        self._schema_json: Callable[[str], dict[str, Any]] | None = None
        self._opened_s = 0.0
        self._next_space = 0.0
        self._next_retain = 0.0
        self._ended = ""  # why the previous file ended, for the next one's part record
        first.parent.mkdir(parents=True, exist_ok=True)
        self._space()  # a disk already below the floor: start stopped, say so
        if self.file is None and not self.floor.stopped:
            self._open()
        self._retain()

    # -- what the writer thread calls (RecordingFile's interface) ---------------
    @property
    def path(self) -> Path:
        return self.files[-1] if self.files else self.first

    @property
    def schema_json(self) -> Callable[[str], dict[str, Any]] | None:
        return self._schema_json

    @schema_json.setter
    def schema_json(self, fn: Callable[[str], dict[str, Any]]) -> None:
        self._schema_json = fn
        if self.file is not None:
            self.file.schema_json = fn

    def add(self, record: Any) -> None:
        if self.file is None:
            self.dropped += 1
            self.floor.dropped += 1
            return
        try:
            self.file.add(record)
        except OSError as exc:
            self._write_failed(exc)
            return
        self.messages += 1

    def metadata(self, name: str, data: dict[str, str]) -> None:
        if name in ("opportune", "clock"):
            self.repeated[name] = dict(data)
        if self.file is None:
            return
        try:
            self.file.metadata(name, data)
        except OSError as exc:
            self._write_failed(exc)

    def flush(self) -> None:
        """The writer's periodic flush: then split, free space, retention."""
        if self.file is not None:
            try:
                self.file.flush()
            except OSError as exc:
                self._write_failed(exc)
        now = self._clock()
        if self.file is not None:
            why = split_due(self.limits, self.file.size, self._opened_s, now)
            if why is not None:
                self._split(why)
        if now >= self._next_space:
            self._space()
        if now >= self._next_retain:
            self._retain()

    def close(self) -> None:
        if self.file is not None:
            self._finish(self.file)
            self.file = None

    # -- splitting ---------------------------------------------------------------
    def _open(self) -> None:
        self.part += 1
        path = part_path(self.first, self.part)
        while path.exists() and self.part > 1:  # never over a file (a restart's, a copy)
            self.part += 1
            path = part_path(self.first, self.part)
        try:
            file = RecordingFile(
                path, self.repeated["opportune"], chunk_bytes=self.chunk_bytes,
                schema_json=self._schema_json, compression=self.limits.compression,
            )  # fmt: skip
            for name, data in self.repeated.items():
                if name != "opportune":
                    file.metadata(name, data)
            file.metadata("part", {"part": str(self.part), "first": self.first.name, "after": self._ended})
            file.flush()
        except OSError as exc:  # no room even for a header: stopped until there is
            log.warning("could not start %s: %s", path, exc)
            self._stop(f"could not start {path.name} ({exc.strerror or exc})")
            return
        self.file = file
        self.files.append(path)
        self._opened_s = self._clock()

    def _split(self, why: str) -> None:
        assert self.file is not None
        old = self.file
        self._finish(old)
        self.file = None
        self._ended = why
        self._open()
        if self.file is not None:
            self.say("split", f"{old.path.name} ended ({why}), {self.file.path.name} started")
        self._retain()

    def _finish(self, file: RecordingFile) -> None:
        try:
            file.close()
        except OSError as exc:  # the summary did not fit: the file reads without it (a cut file)
            log.warning("%s finished without its summary: %s", file.path, exc)
            file.abandon()

    # -- the free-space floor ------------------------------------------------------
    def _space(self) -> None:
        self._next_space = self._clock() + SPACE_EVERY_S
        try:
            free = self._free(self.first.parent)
        except OSError:
            return
        change = self.floor.check(free, self._wall())
        if change == "stop":
            self._stopped(
                f"{free // (1024 * 1024)} MiB free on {self.first.parent}, below the floor of "
                f"{self.limits.min_free_mib:g} MiB"
            )
        elif change == "start":
            self._started(free)

    def _write_failed(self, exc: OSError) -> None:
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise exc
        self._stop(f"the disk of {self.first.parent} is full ({exc.strerror})")

    def _stop(self, why: str) -> None:
        if self.floor.stop(self._wall()) is not None:
            self._stopped(why)
        elif self.file is not None:
            self._close_stopped()

    def _stopped(self, why: str) -> None:
        self._close_stopped()
        self.say(
            "stop",
            f"recording stopped: {why}; the file so far is finished, nothing is written until "
            f"{self.floor.start_at // (1024 * 1024)} MiB are free, then it starts again by itself",
        )

    def _close_stopped(self) -> None:
        if self.file is not None:
            file, self.file = self.file, None
            self._ended = "space"
            self._finish(file)

    def _started(self, free: int) -> None:
        stopped_s = self._wall() - self.floor.since_s
        lost = self.floor.dropped
        self._open()
        if self.file is None:  # the disk filled again at once: stopped (said), try again later
            return
        self.say(
            "start",
            f"recording again in {self.file.path.name}: {free // (1024 * 1024)} MiB free; "
            f"{lost} messages of {stopped_s:.0f} s not recorded",
        )

    # -- retention ---------------------------------------------------------------------
    def _retain(self) -> None:
        self._next_retain = self._clock() + RETAIN_EVERY_S
        lim = self.limits
        if not lim.keep_files and not lim.keep_days:
            return
        series = series_of(name_of(self.first)[0])
        weighed = []
        for p in self.first.parent.glob("*.mcap"):
            if series_of(name_of(p)[0]) != series:
                continue
            try:
                st = p.stat()
            except OSError:
                continue  # gone meanwhile
            weighed.append(Kept(p, st.st_mtime, st.st_size))
        for p in expired(weighed, lim, self._wall(), self.path if self.file is not None else Path()):
            try:
                p.unlink()
            except OSError as exc:
                log.warning("retention could not delete %s: %s", p, exc)
                continue
            self.deleted.append(p)
            self.say("deleted", f"{p.name} deleted (retention: keep_files {lim.keep_files}, keep_days {lim.keep_days:g})")
