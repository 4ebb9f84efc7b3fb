"""The task layer's journal: its pool on disk, in SQLite, so a restart loses nothing.

A user is told "accepted" only once the pool holding the task is on disk: the
peer saves the journal after every change and before it replies (see
``peer.py``).  After a SIGKILL and a restart, the task layer of the same
mission reads it back, every task in its last known state, the subtasks done,
the one running and the schedule, and the robot goes on.

What is saved is the core's durable state (:class:`Saved`), each row a msgspec
JSON document: one row per task (only the tasks that changed are written
again) and a few rows of the rest.  Each save is one transaction; SQLite in
WAL mode with ``synchronous=FULL`` makes it durable once it returns, also
against a power cut.

The journal belongs to one mission (its clock epoch).  A journal left by an
earlier mission (another ``opportune up``) does not mix with this one: its
times mean other instants.  It is moved aside (``<file>.<epoch>.old``), said in
the log with how many tasks it held, and a new one is started.
"""

from __future__ import annotations

import logging
import sqlite3
from pathlib import Path

import msgspec

from opportune.schemas.pool import PooledTask
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.task import Subtask

log = logging.getLogger("opportune.task.journal")

FORMAT = 1  # the layout of the rows; a journal of another format is not read


class SavedRun(msgspec.Struct, frozen=True, kw_only=True):
    """The subtask commanded down and not finished yet."""

    subtask: Subtask
    started_s: int
    expected_end_s: int


class SavedRest(msgspec.Struct, frozen=True, kw_only=True):
    """Everything of the core's state but the tasks."""

    completed: dict[str, int] = {}  # subtask id -> its end time
    executed: list[ScheduledSubtask] = []
    running: SavedRun | None = None
    started: dict[str, int] = {}  # subtask id -> when it was dispatched
    schedule: Schedule | None = None
    solves: int = 0  # solve requests sent so far: their ids stay unique across a restart
    orphan: Subtask | None = None  # the subtask that ran when the subtask layer went away


class Saved(msgspec.Struct, frozen=True, kw_only=True):
    tasks: list[PooledTask] = []  # in the order they entered the pool
    rest: SavedRest = SavedRest()


class JournalError(Exception):
    pass


class Journal:
    """One SQLite file; ``save`` writes what changed since the last save."""

    def __init__(self, path: Path, epoch: float) -> None:
        self.path = path
        self.epoch = epoch
        path.parent.mkdir(parents=True, exist_ok=True)
        self._written: dict[str, bytes] = {}  # task id -> the row as last written
        self._rest = b""
        self._order: dict[str, int] = {}
        try:
            self.db = self._open()
            self.archived = self._check_mission()
        except sqlite3.DatabaseError as exc:
            raise JournalError(f"{path}: not a journal Opportune can read ({exc})") from exc

    def _open(self) -> sqlite3.Connection:
        db = sqlite3.connect(self.path, isolation_level=None)  # transactions are explicit
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=FULL")
        db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        db.execute("CREATE TABLE IF NOT EXISTS task (id TEXT PRIMARY KEY, seq INTEGER NOT NULL, body BLOB NOT NULL)")
        db.execute("CREATE TABLE IF NOT EXISTS rest (id INTEGER PRIMARY KEY CHECK (id = 0), body BLOB NOT NULL)")
        return db

    def _meta(self) -> dict[str, str]:
        return dict(self.db.execute("SELECT key, value FROM meta").fetchall())

    def _check_mission(self) -> Path | None:
        """Keep the file if it is this mission's (or new); else move it aside and start anew."""
        meta = self._meta()
        if not meta:
            self._stamp()
            return None
        if meta.get("format") == str(FORMAT) and meta.get("epoch") == repr(self.epoch):
            return None
        held = self.db.execute("SELECT COUNT(*) FROM task").fetchone()[0]
        self.db.close()
        old = self.path.with_name(f"{self.path.name}.{meta.get('epoch', 'unknown')}.old")
        for suffix in ("", "-wal", "-shm"):
            part = Path(f"{self.path}{suffix}")
            if part.exists():
                part.rename(Path(f"{old}{suffix}"))
        log.warning(
            "journal %s is of another mission (epoch %s, format %s, %d tasks): moved to %s; starting an empty pool",
            self.path, meta.get("epoch"), meta.get("format"), held, old,
        )  # fmt: skip
        self.db = self._open()
        self._stamp()
        return old

    def _stamp(self) -> None:
        with self.db:
            self.db.execute("BEGIN")
            self.db.executemany(
                "INSERT OR REPLACE INTO meta VALUES (?, ?)", [("format", str(FORMAT)), ("epoch", repr(self.epoch))]
            )

    def load(self) -> Saved | None:
        """The pool saved by this mission's previous task layer, None if there is none."""
        rows = self.db.execute("SELECT id, seq, body FROM task ORDER BY seq").fetchall()
        rest = self.db.execute("SELECT body FROM rest WHERE id = 0").fetchone()
        if not rows and rest is None:
            return None
        try:
            tasks = [msgspec.json.decode(body, type=PooledTask) for _, _, body in rows]
            saved_rest = msgspec.json.decode(rest[0], type=SavedRest) if rest else SavedRest()
        except msgspec.DecodeError as exc:
            raise JournalError(f"{self.path}: a row does not decode ({exc})") from exc
        self._written = {task_id: bytes(body) for task_id, _, body in rows}
        self._order = {task_id: seq for task_id, seq, _ in rows}
        self._rest = bytes(rest[0]) if rest else b""
        return Saved(tasks=tasks, rest=saved_rest)

    def save(self, saved: Saved) -> int:
        """Write what changed, in one transaction; returns how many rows were written."""
        changed: list[tuple[str, int, bytes]] = []
        for task in saved.tasks:
            body = msgspec.json.encode(task)
            if self._written.get(task.task.id) != body:
                seq = self._order.setdefault(task.task.id, len(self._order))
                changed.append((task.task.id, seq, body))
        kept = {t.task.id for t in saved.tasks}
        gone = [task_id for task_id in self._written if task_id not in kept]  # left the pool
        rest = msgspec.json.encode(saved.rest)
        rest_changed = rest != self._rest
        if not changed and not gone and not rest_changed:
            return 0
        with self.db:  # commits (durably: synchronous=FULL) or rolls back
            self.db.execute("BEGIN")
            self.db.executemany("INSERT OR REPLACE INTO task VALUES (?, ?, ?)", changed)
            self.db.executemany("DELETE FROM task WHERE id = ?", [(t,) for t in gone])
            if rest_changed:
                self.db.execute("INSERT OR REPLACE INTO rest VALUES (0, ?)", (rest,))
        for task_id, _, body in changed:
            self._written[task_id] = body
        for task_id in gone:
            del self._written[task_id]
        self._rest = rest
        return len(changed) + len(gone) + rest_changed

    def close(self) -> None:
        self.db.close()
