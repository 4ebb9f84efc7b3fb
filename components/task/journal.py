"""The task layer's journal: its pool on disk, in SQLite, so a restart loses nothing.

A user is told "accepted" only once the pool holding the task is on disk: the
peer saves the journal after every change and before it replies (see
``peer.py``).  After a SIGKILL and a restart, the task layer of the same
mission reads it back, every task in its last known state, the subtasks done,
the one running and the schedule, and the robot goes on.

What is saved is the core's durable state, the value :class:`~.held.Kept`
itself, each row a msgspec JSON document: one row per task (a
:class:`~.held.Held`; only the tasks that changed are written again) and a row
of the rest (the value with no tasks).  Reading it back is decoding those rows
into the same value.  Each save is one transaction; SQLite in WAL
mode with ``synchronous=FULL`` makes it durable once it returns, also against
a power cut.  After each save the WAL is folded into the file and emptied
(a checkpoint), so the file alone holds the last save: a WAL lost or
overwritten later loses nothing.

The journal knows what it should hold.  Its ``header`` row says the format,
the mission (its clock epoch), how many saves there were and, written in the
same transaction as the rows, how many tasks the last one held and a digest
of every row.  At open, ``PRAGMA integrity_check`` must pass, the header must
be there and the rows must match it: a journal that does not read back whole
(emptied, a table dropped, rows lost or changed, pages damaged) is a
:class:`JournalError` naming the file, and the task layer stops rather than
resume with a pool that lost tasks.  A new journal is built beside its place
(``<file>.new``) and renamed into it, so a file at the journal's path always
had its header.

The journal belongs to one mission.  A journal left by an earlier mission
(another ``opportune up``) does not mix with this one: its times mean other
instants.  It is moved aside (``<file>.<epoch>.old``), said in the log with
how many tasks it held, and a new one is started.  One of this mission in
another format is refused (it holds this mission's pool).  A save that fails (a full
disk) raises :class:`JournalWriteError` and leaves the file as it was.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import sqlite3
import time
from pathlib import Path

import msgspec

from opportune.components.errors import OpportuneError

from .held import Held, Kept

log = logging.getLogger("opportune.task.journal")

FORMAT = 2  # the layout of the tables; a journal of another format is moved aside, not read


class JournalError(OpportuneError):
    """A journal that cannot be used: not a journal, damaged, or unreadable; the message names the file."""


class JournalWriteError(JournalError):
    """A save that did not reach the disk (full, read-only, gone): the file is as before it."""


_TABLES = (
    "CREATE TABLE header (id INTEGER PRIMARY KEY CHECK (id = 0), format INTEGER NOT NULL, "
    "epoch TEXT NOT NULL, created_utc TEXT NOT NULL, saves INTEGER NOT NULL, tasks INTEGER NOT NULL, "
    "digest TEXT NOT NULL)",
    "CREATE TABLE task (id TEXT PRIMARY KEY, seq INTEGER NOT NULL, body BLOB NOT NULL)",
    "CREATE TABLE rest (id INTEGER PRIMARY KEY CHECK (id = 0), body BLOB NOT NULL)",
)
_MOD = 1 << 64
_REST = "\0rest"  # the rest row's key in the digest (no task id holds a NUL)
_NO_RESUME = "the task layer does not resume from it"


def _row_hash(key: str, body: bytes) -> int:
    return int.from_bytes(hashlib.blake2b(key.encode() + b"\0" + body, digest_size=8).digest(), "big")


def _digest(total: int) -> str:
    return f"{total % _MOD:016x}"


class _Header(msgspec.Struct, frozen=True, kw_only=True):
    format: int
    epoch: str
    saves: int = 0
    tasks: int = 0
    digest: str = _digest(0)


class Journal:
    """One SQLite file; ``save`` writes what changed since the last save."""

    def __init__(self, path: Path, epoch: float) -> None:
        self.path = path
        self.epoch = epoch
        self.archived: Path | None = None
        path.parent.mkdir(parents=True, exist_ok=True)
        self._written: dict[str, bytes] = {}  # task id -> the row as last written
        self._hashes: dict[str, int] = {}  # task id -> its row's share of the digest
        self._order: dict[str, int] = {}
        self._rows: list[tuple[str, int, bytes]] = []  # as read at open, for load()
        self._rest = b""
        self._total = 0  # the digest of every row, a sum of their hashes
        self.saves = 0
        try:
            if not path.exists():
                self._create()
            self.db = self._open()
            header = self._header()
            if header.epoch == repr(epoch) and header.format != FORMAT:
                # this mission's pool, in a layout this version cannot read: starting
                # empty would take back what its owners were told
                raise JournalError(
                    f"{path}: a journal of this mission in format {header.format}, which this version "
                    f"(format {FORMAT}) cannot read; {_NO_RESUME}"
                )
            if header.epoch != repr(epoch):
                self.archived = self._archive(header)
                self._create()
                self.db = self._open()
                header = self._header()
            self._verify(header)
        except (sqlite3.DatabaseError, UnicodeDecodeError, ValueError, OverflowError) as exc:  # damaged bytes
            raise JournalError(
                f"{path}: damaged, or not a journal Opportune can read ({exc}); {_NO_RESUME}"
            ) from None

    # -- opening ------------------------------------------------------------
    def _create(self) -> None:
        """A new, empty journal with its header, built beside the path and renamed
        into it: a file at the journal's path always had its header."""
        new = self.path.with_name(self.path.name + ".new")
        for suffix in ("", "-journal", "-wal", "-shm"):
            Path(f"{new}{suffix}").unlink(missing_ok=True)
        db = sqlite3.connect(new, isolation_level=None)
        try:
            db.execute("PRAGMA synchronous=FULL")
            db.execute("BEGIN")
            for table in _TABLES:
                db.execute(table)
            created = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
            db.execute(
                "INSERT INTO header VALUES (0, ?, ?, ?, 0, 0, ?)",
                (FORMAT, repr(self.epoch), created, _digest(0)),
            )
            db.execute("COMMIT")
        finally:
            db.close()
        os.replace(new, self.path)
        _sync_folder(self.path.parent)

    def _open(self) -> sqlite3.Connection:
        db = sqlite3.connect(self.path, isolation_level=None)  # transactions are explicit
        try:
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=FULL")
            problems = [row[0] for row in db.execute("PRAGMA integrity_check(5)")]
        except sqlite3.DatabaseError:
            db.close()
            raise
        if problems != ["ok"]:
            db.close()
            raise JournalError(
                f"{self.path}: damaged, its integrity check fails ({'; '.join(problems)}): "
                f"it does not read back whole; {_NO_RESUME}"
            )
        return db

    def _header(self) -> _Header:
        tables = {row[0] for row in self.db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "header" not in tables:
            if "meta" in tables:  # format 1 kept its header as key-value rows
                meta = dict(self.db.execute("SELECT key, value FROM meta").fetchall())
                return _Header(format=int(meta.get("format", 1)), epoch=str(meta.get("epoch", "unknown")))
            size = self.path.stat().st_size
            what = (
                "is empty (0 bytes)"
                if size == 0
                else f"has no header ({size} bytes; tables: {', '.join(sorted(tables)) or 'none'})"
            )
            raise JournalError(
                f"{self.path}: {what}, but a journal Opportune writes always has one: it was "
                f"damaged, and the pool it held is lost; {_NO_RESUME}"
            )
        missing = sorted({"task", "rest"} - tables)
        if missing:
            raise JournalError(
                f"{self.path}: has no table {', '.join(missing)}: it was damaged, and the pool it held "
                f"is lost; {_NO_RESUME}"
            )
        row = self.db.execute("SELECT format, epoch, saves, tasks, digest FROM header WHERE id = 0").fetchone()
        if row is None:
            raise JournalError(f"{self.path}: its header row is missing: it was damaged; {_NO_RESUME}")
        return _Header(format=row[0], epoch=row[1], saves=row[2], tasks=row[3], digest=row[4])

    def _archive(self, header: _Header) -> Path:
        """Move a journal of another mission (or format) aside."""
        held = 0
        with contextlib.suppress(sqlite3.DatabaseError):
            held = self.db.execute("SELECT COUNT(*) FROM task").fetchone()[0]
        self.db.close()
        old = self.path.with_name(f"{self.path.name}.{header.epoch}.old")
        for suffix in ("", "-wal", "-shm"):
            part = Path(f"{self.path}{suffix}")
            if part.exists():
                part.rename(Path(f"{old}{suffix}"))
        log.warning(
            "journal %s is of another mission (epoch %s, format %s, %d tasks): moved to %s; starting an empty pool",
            self.path, header.epoch, header.format, held, old,
        )  # fmt: skip
        return old

    def _verify(self, header: _Header) -> None:
        """Read every row and check them against the header's count and digest."""
        rows = [
            (str(r[0]), int(r[1]), _blob(r[2]))
            for r in self.db.execute("SELECT id, seq, body FROM task ORDER BY seq")
        ]
        rest = self.db.execute("SELECT body FROM rest WHERE id = 0").fetchone()
        hashes = {task_id: _row_hash(task_id, body) for task_id, _, body in rows}
        rest_body = _blob(rest[0]) if rest is not None else b""
        total = sum(hashes.values()) + (_row_hash(_REST, rest_body) if rest is not None else 0)
        whole = len(rows) == header.tasks and _digest(total) == header.digest
        if not whole or (header.saves > 0) != (rest is not None):
            found = f"{len(rows)} tasks" + (
                "" if rest is not None or not header.saves else " and no rest row"
            )
            if len(rows) == header.tasks:
                found += " whose rows differ from what was saved"
            raise JournalError(
                f"{self.path}: does not read back whole: its last save (save {header.saves}) held "
                f"{header.tasks} tasks, the file holds {found}; {_NO_RESUME} (a pool that lost "
                "tasks would take back what their owners were told)"
            )
        self._rows = rows
        self._written = {task_id: body for task_id, _, body in rows}
        self._hashes = hashes
        self._order = {task_id: seq for task_id, seq, _ in rows}
        self._rest = rest_body
        self._total = total
        self.saves = header.saves

    def load(self) -> Kept | None:
        """The state saved by this mission's previous task layer, None if there is none."""
        if self.saves == 0:
            return None
        try:
            held = [msgspec.json.decode(body, type=Held) for _, _, body in self._rows]
            rest = msgspec.json.decode(self._rest, type=Kept)
        except msgspec.DecodeError as exc:
            raise JournalError(f"{self.path}: a row does not decode ({exc})") from None
        if rest.tasks:
            raise JournalError(f"{self.path}: its rest row holds tasks, which have rows of their own")
        return msgspec.structs.replace(rest, tasks={h.task.id: h for h in held})

    # -- saving -------------------------------------------------------------
    def save(self, saved: Kept) -> int:
        """Write what changed, in one transaction; returns how many rows were written.

        Raises :class:`JournalWriteError` when the save did not reach the disk:
        the file, and what this object knows of it, are as before."""
        changed: list[tuple[str, int, bytes]] = []
        order = dict(self._order)
        for task_id, held in saved.tasks.items():
            body = msgspec.json.encode(held)
            if self._written.get(task_id) != body:
                seq = order.setdefault(task_id, len(order))
                changed.append((task_id, seq, body))
        kept = saved.tasks.keys()
        gone = [task_id for task_id in self._written if task_id not in kept]  # left the pool
        rest = msgspec.json.encode(msgspec.structs.replace(saved, tasks={}))
        rest_changed = rest != self._rest or self.saves == 0
        if not changed and not gone and not rest_changed:
            return 0
        hashes = {task_id: _row_hash(task_id, body) for task_id, _, body in changed}
        total = self._total - sum(self._hashes.get(t, 0) for t in [*hashes, *gone]) + sum(hashes.values())
        if rest_changed:
            total += _row_hash(_REST, rest) - (_row_hash(_REST, self._rest) if self.saves else 0)
        try:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.executemany("INSERT OR REPLACE INTO task VALUES (?, ?, ?)", changed)
            self.db.executemany("DELETE FROM task WHERE id = ?", [(t,) for t in gone])
            if rest_changed:
                self.db.execute("INSERT OR REPLACE INTO rest VALUES (0, ?)", (rest,))
            self.db.execute(
                "UPDATE header SET saves = ?, tasks = ?, digest = ? WHERE id = 0",
                (self.saves + 1, len(kept), _digest(total)),
            )
            self.db.execute("COMMIT")  # durable once it returns (synchronous=FULL)
        except sqlite3.Error as exc:
            if self.db.in_transaction:
                with contextlib.suppress(sqlite3.Error):  # or SQLite rolled it back itself
                    self.db.execute("ROLLBACK")
            raise JournalWriteError(f"{self.path}: the save did not reach the disk ({exc})") from None
        for task_id, _, body in changed:
            self._written[task_id] = body
        for task_id in gone:
            del self._written[task_id]
            del self._hashes[task_id]
            order.pop(task_id, None)
        self._hashes.update(hashes)
        self._order = order
        self._rest = rest
        self._total = total
        self.saves += 1
        self._fold()
        return len(changed) + len(gone) + rest_changed

    def _fold(self) -> None:
        """Fold the WAL into the file and empty it, so the file alone holds the last
        save.  A fold that fails (no room to grow the file) loses nothing: the
        save is in the WAL, and the next save folds again."""
        try:
            self.db.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()
        except sqlite3.Error as exc:
            log.debug("journal %s: the WAL stays until the next save (%s)", self.path, exc)

    def close(self) -> None:
        self.db.close()


def _blob(value: object) -> bytes:
    """A row's body as bytes (a hand that edited the file may have left text, or a number)."""
    return value if isinstance(value, bytes) else str(value).encode()


def _sync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX: fsync the directory)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
