"""A damaged journal is never read back as a smaller pool (issue 14).

Each test has a real task layer core save six accepted tasks in a child
process that then dies without closing the journal (as after a SIGKILL: its
WAL stays on disk), damages the files the way a disk or a careless hand
would, and opens the journal again.  Either every task comes back, or the
journal is refused with an error naming the file: never an empty pool.

A task layer started on a damaged journal stops, naming the file (issue 14).

The real peer process, on a journal that six tasks were saved in and that was
then damaged three ways; it must exit with an error that names the file, not
come up with an empty pool."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from opportune.components.task.journal import Journal, JournalError
from tests.conftest import ROOT

pytestmark = pytest.mark.slow  # every test here starts processes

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


def _zero_length(path: Path) -> None:
    path.write_bytes(b"")
    for suffix in ("-wal", "-shm"):
        Path(f"{path}{suffix}").unlink(missing_ok=True)


def _dropped_table(path: Path) -> None:
    db = sqlite3.connect(path)
    db.execute("DROP TABLE task")
    db.commit()
    db.close()


def _rows_lost(path: Path) -> None:
    db = sqlite3.connect(path)
    db.execute("DELETE FROM task WHERE seq >= 3")
    db.commit()
    db.close()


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


def test_a_journal_of_this_mission_in_another_format_is_refused_not_started_anew(tmp_path):
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path)
    db = sqlite3.connect(path)
    db.execute("UPDATE header SET format = 9")
    db.commit()
    db.close()
    with pytest.raises(JournalError, match=r"task\.sqlite.*format 9"):
        _reopen(path)


@pytest.mark.parametrize("damage", [_zero_length, _dropped_table, _rows_lost], ids=lambda f: f.__name__[1:])
def test_the_task_layer_stops_on_a_damaged_journal_naming_it(tmp_path, damage):
    epoch = time.time() - 5
    path = tmp_path / "task.sqlite"
    _killed_after_saving(path, epoch=epoch)
    damage(path)
    config = {
        "robot": f"damaged-{os.getpid()}",
        "name": "task",
        "epoch": epoch,
        "journal": str(path),
        "listen": ["tcp/127.0.0.1:0"],
    }
    done = subprocess.run(
        [sys.executable, "-m", "opportune.components.task.peer", "--config", json.dumps(config)],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
    )  # fmt: skip
    print(done.stderr)
    assert done.returncode == 1
    assert "cannot use the journal" in done.stderr and str(path) in done.stderr
    assert "does not resume" in done.stderr
    assert "Traceback" not in done.stderr
