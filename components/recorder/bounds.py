"""Pure: what keeps a recording bounded, for a robot that runs for weeks.

Four limits, a deployment's options (``[recording]`` in its file; rosbag2's
``max_bag_size`` and ``max_bag_duration`` are the model for the first two):

- **split by size** (``max_file_mib``) and **by duration**
  (``max_file_minutes``): the file being written is finished (index and
  summary) and the next one started, ``<name>.mcap`` then ``<name>.002.mcap``,
  ``<name>.003.mcap``...; together they are one recording (:func:`parts_of`);
- **retention** (``keep_files``, ``keep_days``): the recordings of one
  deployment and robot in the folder (every run's files, not only this one's)
  beyond the newest N files, or older than N days, are deleted; the file being
  written never is;
- **a free-space floor** (``min_free_mib``): below it the recorder stops
  writing (the file so far finished, readable) and starts again by itself
  once the free space is back above the floor plus a margin, so that the
  journal, on the same disk, always has room to save the pool.

Nothing here touches a file: the recorder's writer (``rotation.py``) asks
these functions and does what they say.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import msgspec

MIB = 1024 * 1024
DAY_S = 86_400.0

Compression = Literal["zstd", "lz4", "none"]


class Limits(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A recording's bounds: ``[recording]`` in a deployment file, ``limits`` in a recorder's config."""

    # a new file once this one holds this many MiB (0: no split by size)
    max_file_mib: Annotated[float, msgspec.Meta(ge=0, le=1024 * 1024)] = 256.0
    # ... or has been written for this many minutes (0: no split by duration)
    max_file_minutes: Annotated[float, msgspec.Meta(ge=0, le=525_600)] = 60.0
    # keep the newest N files of this deployment and robot (0: every one)
    keep_files: Annotated[int, msgspec.Meta(ge=0, le=1_000_000)] = 0
    # keep files younger than N days (0: forever)
    keep_days: Annotated[float, msgspec.Meta(ge=0, le=36_500)] = 14.0
    # stop writing while the disk has less than this many MiB free (0: only when it is full)
    min_free_mib: Annotated[float, msgspec.Meta(ge=0, le=1024 * 1024)] = 256.0
    # chunk compression
    compression: Compression = "zstd"

    @property
    def max_file_bytes(self) -> int:
        return int(self.max_file_mib * MIB)

    @property
    def max_file_s(self) -> float:
        return self.max_file_minutes * 60.0

    @property
    def min_free_bytes(self) -> int:
        return int(self.min_free_mib * MIB)


def split_due(limits: Limits, size_bytes: int, opened_s: float, now_s: float) -> str | None:
    """Why the file being written should end now ("size", "duration"), or None."""
    if limits.max_file_bytes and size_bytes >= limits.max_file_bytes:
        return "size"
    if limits.max_file_s and now_s - opened_s >= limits.max_file_s:
        return "duration"
    return None


# -- the files of a recording -------------------------------------------------

_PART = re.compile(r"^(?P<base>.+)\.(?P<part>\d{3,})\.mcap$")
# the time the recorder (or the launcher) puts in a file's name, and a restart's "-k"
_STAMP = re.compile(r"-\d{8}-\d{6}(-\d+)?$")


def part_path(first: Path, part: int) -> Path:
    """The ``part``-th file of the recording whose first file is ``first`` (part 1 is ``first``)."""
    if part <= 1:
        return first
    return first.with_name(f"{first.name.removesuffix('.mcap')}.{part:03d}.mcap")


def name_of(path: Path) -> tuple[str, int]:
    """(the recording's name, the part number) of one of its files: ``x.mcap`` (x, 1), ``x.002.mcap`` (x, 2)."""
    m = _PART.match(path.name)
    if m is not None:
        return m["base"], int(m["part"])
    return path.name.removesuffix(".mcap"), 1


def series_of(name: str) -> str:
    """The recordings a retention rule counts together: one deployment and robot's
    (``office-r1-20261223-093000`` is of ``office-r1``); a name without a time is its own."""
    return _STAMP.sub("", name)


def parts_of(files: Iterable[Path], name: str) -> list[Path]:
    """The files of recording ``name`` among ``files``, in order."""
    mine = [(name_of(p)[1], p) for p in files if p.name.endswith(".mcap") and name_of(p)[0] == name]
    return [p for _, p in sorted(mine)]


def recordings_in(files: Iterable[Path]) -> dict[str, list[Path]]:
    """The recordings among ``files`` (a folder's): name -> its files in order."""
    out: dict[str, list[tuple[int, Path]]] = {}
    for p in files:
        if p.name.endswith(".mcap"):
            name, part = name_of(p)
            out.setdefault(name, []).append((part, p))
    return {name: [p for _, p in sorted(parts)] for name, parts in sorted(out.items())}


@dataclass(frozen=True)
class Kept:
    """One file a retention rule weighs: where, when it was last written, how big."""

    path: Path
    mtime_s: float
    size: int


def expired(files: Iterable[Kept], limits: Limits, now_s: float, writing: Path) -> list[Path]:
    """The files a retention rule deletes, oldest first: beyond the newest ``keep_files``
    (the one being written counts, and is never deleted), or older than ``keep_days``.
    ``files`` are those of one series (:func:`series_of`)."""
    newest_first = sorted(files, key=lambda f: (f.mtime_s, name_of(f.path)[1]), reverse=True)
    gone: list[Path] = []
    kept = 0
    for f in newest_first:
        if f.path == writing:
            kept += 1
            continue
        too_many = limits.keep_files and kept >= limits.keep_files
        too_old = limits.keep_days and now_s - f.mtime_s > limits.keep_days * DAY_S
        if too_many or too_old:
            gone.append(f.path)
        else:
            kept += 1
    return gone[::-1]


# -- the free-space floor -------------------------------------------------------


def resume_at(limits: Limits, chunk_bytes: int) -> int:
    """The free space at which a stopped recorder starts again: the floor and a
    margin (a quarter of it, at least two chunks and a file's header), so it does
    not start and stop at every chunk."""
    floor = limits.min_free_bytes
    return floor + max(floor // 4, 2 * chunk_bytes + 64 * 1024)


Space = Literal["stop", "start"]


@dataclass
class Floor:
    """The free-space floor as a state: :meth:`check` says only the changes
    ("stop", "start"), so each is said once."""

    stop_below: int
    start_at: int
    stopped: bool = False
    since_s: float = 0.0  # when it stopped
    dropped: int = 0  # messages not written while stopped

    @classmethod
    def of(cls, limits: Limits, chunk_bytes: int) -> Floor:
        return cls(stop_below=limits.min_free_bytes, start_at=resume_at(limits, chunk_bytes))

    def check(self, free_bytes: int, now_s: float) -> Space | None:
        if not self.stopped and free_bytes < self.stop_below:
            return self.stop(now_s)
        if self.stopped and free_bytes >= self.start_at:
            self.stopped = False
            return "start"
        return None

    def stop(self, now_s: float) -> Space | None:
        """Stopped (below the floor, or a write found the disk full); "stop" unless it already was."""
        if self.stopped:
            return None
        self.stopped, self.since_s, self.dropped = True, now_s, 0
        return "stop"
