"""A damaged journal is never read back as a smaller pool (issue 14).

Each test has a real task layer core save six accepted tasks in a child
process that then dies without closing the journal (as after a SIGKILL: its
WAL stays on disk), damages the files the way a disk or a careless hand
would, and opens the journal again.  Either every task comes back, or the
journal is refused with an error naming the file: never an empty pool.
"""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from opportune.components.task.journal import Journal, JournalError

EPOCH = 1_800_000_000.5
TASKS = 6

# The child: six tasks accepted through the cores, the journal saved after each
# (as the peer saves before it answers), then an exit that skips every close.
_WRITER = textwrap.dedent(
    """
    import os, sys
    import msgspec
    from opportune.components.domain.building import find_map
    from opportune.components.task.journal import Journal
    from tests.unit.cores import NOTE, World

    world = World(find_map("office"))
    journal = Journal(__import__("pathlib").Path(sys.argv[1]), float(sys.argv[2]))
    for k in range(int(sys.argv[3])):
        world.submit(msgspec.structs.replace(NOTE, owner=f"Owner{k}"))
        journal.save(world.task.saved())
    os._exit(0)  # no close: the WAL and the shared memory file stay, as after a SIGKILL
    """
)


def _killed_after_saving(path: Path, tasks: int = TASKS, epoch: float = EPOCH) -> None:
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run(
        [sys.executable, "-c", _WRITER, str(path), repr(epoch), str(tasks)],
        capture_output=True, text=True, timeout=60, env=env, cwd=root,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr


def _wal(path: Path) -> Path:
    return Path(f"{path}-wal")


def _reopen(path: Path) -> list[str]:
    """The task ids a task layer would resume with (raises JournalError when refused)."""
    saved = Journal(path, EPOCH).load()
    return list(saved.tasks) if saved is not None else []


def test_an_undamaged_journal_reads_back_every_task(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path)
    assert len(_reopen(path)) == TASKS


def test_a_zero_length_journal_with_its_wal_removed_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path)
    path.write_bytes(b"")
    _wal(path).unlink(missing_ok=True)
    Path(f"{path}-shm").unlink(missing_ok=True)
    with pytest.raises(JournalError, match=r"task\.sqlite.*(empty|header)"):
        _reopen(path)


def test_garbage_in_the_wal_never_gives_an_empty_pool(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path)
    wal = _wal(path)
    size = max(wal.stat().st_size if wal.exists() else 0, 64 * 1024)
    wal.write_bytes(os.urandom(size))
    try:
        ids = _reopen(path)
    except JournalError as exc:  # refused, naming the file: the operator decides
        assert "task.sqlite" in str(exc)
    else:  # or read back whole: every task of the last save
        assert len(ids) == TASKS, ids


def test_a_dropped_table_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path)
    db = sqlite3.connect(path)
    db.execute("DROP TABLE task")
    db.commit()
    db.close()
    with pytest.raises(JournalError, match=r"task\.sqlite"):
        _reopen(path)


def test_rows_deleted_behind_its_back_are_refused_naming_the_file(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path)
    db = sqlite3.connect(path)
    db.execute("DELETE FROM task WHERE seq = 2")
    db.commit()
    db.close()
    with pytest.raises(JournalError, match=r"task\.sqlite.*(hold|held|whole)"):
        _reopen(path)


def test_a_row_changed_behind_its_back_is_refused(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path)
    db = sqlite3.connect(path)
    db.execute("UPDATE task SET body = replace(body, 'Owner1', 'Owner9')")
    db.commit()
    db.close()
    with pytest.raises(JournalError, match=r"task\.sqlite"):
        _reopen(path)


def test_a_damaged_page_is_found_at_open(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path, tasks=40)  # a few pages
    Journal(path, EPOCH).close()  # a clean close folds the WAL into the file
    data = bytearray(path.read_bytes())
    page = 4096
    assert len(data) >= 10 * page
    data[7 * page : 7 * page + 12] = b"\xff" * 12  # the b-tree header of a page of task rows
    path.write_bytes(bytes(data))
    with pytest.raises(JournalError, match=r"task\.sqlite"):
        _reopen(path)


def test_a_new_journal_is_created_whole_or_not_at_all(tmp_path):
    # what a kill while the journal is being created leaves is a side file, never
    # a journal file without its header
    path = tmp_path / "task.sqlite"
    journal = Journal(path, EPOCH)
    journal.close()
    assert path.stat().st_size > 0
    assert _reopen(path) == []
    assert not list(tmp_path.glob("*.new*"))


def _first_format(path: Path, epoch: float) -> None:
    db = sqlite3.connect(path)  # the layout before the header row: key-value rows in "meta"
    db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
    db.executemany("INSERT INTO meta VALUES (?, ?)", [("format", "1"), ("epoch", repr(epoch))])
    db.execute("CREATE TABLE task (id TEXT PRIMARY KEY, seq INTEGER NOT NULL, body BLOB NOT NULL)")
    db.commit()
    db.close()


def test_a_journal_of_the_first_format_from_an_earlier_mission_is_moved_aside(tmp_path):
    path = tmp_path / "task.sqlite"
    _first_format(path, EPOCH - 3600)
    journal = Journal(path, EPOCH)
    assert journal.archived is not None and journal.archived.exists()
    assert journal.load() is None


def test_a_journal_of_the_first_format_from_this_mission_is_refused(tmp_path):
    path = tmp_path / "task.sqlite"
    _first_format(path, EPOCH)
    with pytest.raises(JournalError, match=r"task\.sqlite.*format 1"):
        Journal(path, EPOCH)


def test_a_journal_of_this_mission_in_another_format_is_refused_not_started_anew(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path)
    db = sqlite3.connect(path)
    db.execute("UPDATE header SET format = 9")
    db.commit()
    db.close()
    with pytest.raises(JournalError, match=r"task\.sqlite.*format 9"):
        _reopen(path)
