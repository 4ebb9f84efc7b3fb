"""The task layer's journal (components/task/journal.py) on a real SQLite file: every task in its last state
after a restart, the core's own state value saved, only what changed written, another mission's journal
moved aside, earlier formats read or refused, a file that is no journal refused with its path."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import msgspec
import pytest

from opportune.components.task.core import TaskLayer
from opportune.components.task.held import Kept
from opportune.components.task.journal import Journal, JournalError
from opportune.components.verify.validator import validate
from opportune.schemas.requests import Accepted
from opportune.schemas.state import RobotState
from tests.unit.cores import COFFEE, NOTE, OPTIONS, World

EPOCH = 1_800_000_000.5


def _reopen(path: Path) -> list[str]:
    """The task ids a task layer would resume with (raises JournalError when refused)."""
    saved = Journal(path, EPOCH).load()
    return list(saved.tasks) if saved is not None else []


def _first_format(path: Path, epoch: float) -> None:
    db = sqlite3.connect(path)  # the layout before the header row: key-value rows in "meta"
    db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
    db.executemany("INSERT INTO meta VALUES (?, ?)", [("format", "1"), ("epoch", repr(epoch))])
    db.execute("CREATE TABLE task (id TEXT PRIMARY KEY, seq INTEGER NOT NULL, body BLOB NOT NULL)")
    db.commit()
    db.close()


def _journal(tmp_path, epoch=EPOCH) -> Journal:
    return Journal(tmp_path / "task.sqlite", epoch)


def _restarted(world: World, journal: Journal) -> TaskLayer:
    """A new task layer, as after a SIGKILL: only what the journal kept."""
    saved = Journal(journal.path, journal.epoch).load()
    assert saved is not None
    fresh = TaskLayer(world.map, "r", OPTIONS)
    fresh.restore(saved, world.now)
    return fresh


def test_a_new_journal_is_created_whole_or_not_at_all(tmp_path):
    # what a kill while the journal is being created leaves is a side file, never
    # a journal file without its header
    path = tmp_path / "task.sqlite"
    journal = Journal(path, EPOCH)
    journal.close()
    assert path.stat().st_size > 0
    assert _reopen(path) == []
    assert not list(tmp_path.glob("*.new*"))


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


def test_a_restarted_task_layer_has_every_task_in_its_last_state(tmp_path, office):
    world = World(office)
    journal = _journal(tmp_path)
    assert isinstance(world.submit(COFFEE), Accepted)
    assert isinstance(world.submit(NOTE), Accepted)
    journal.save(world.task.saved())
    world.run(200)  # the coffee is under way
    journal.save(world.task.saved())
    assert world.task.pool.kept.running is not None

    fresh = _restarted(world, journal)
    assert fresh.task_pool(world.now) == world.task.task_pool(world.now)
    assert fresh.pool.kept.schedule == world.task.pool.kept.schedule
    assert fresh.pool.kept.completed == world.task.pool.kept.completed
    assert fresh.pool.kept.running == world.task.pool.kept.running
    assert fresh.pool.kept.solves == world.task.pool.kept.solves
    # and it goes on: the robot finishes the running subtask, then every task is done
    world.task = fresh
    world.run(3000)
    assert {p.state for p in fresh.task_pool(world.now).tasks} == {"done"}
    assert validate(world.all_subtasks(), office, RobotState(location="Home"), 0, fresh.pool.kept.executed) == []


def test_the_journal_saves_the_cores_state_and_a_restart_decodes_the_same_value(tmp_path, office):
    world = World(office)
    journal = _journal(tmp_path)
    world.submit(COFFEE)
    world.submit(NOTE)
    world.run(500)  # a subtask running, one done, a schedule, solves counted
    assert world.task.pool.kept.running is not None and world.task.pool.kept.completed
    journal.save(world.task.saved())
    loaded = Journal(journal.path, journal.epoch).load()
    assert loaded == world.task.pool.kept  # resuming is decoding: the very value the core holds
    fresh = _restarted(world, journal)
    assert fresh.pool.kept == world.task.pool.kept
    # the saved value is a copy: what the core does next does not change what is on disk
    saved = world.task.saved()
    world.run(3000)
    assert saved == loaded and saved != world.task.pool.kept


def test_a_rest_row_in_the_layout_before_the_state_value_still_decodes(office):
    """Journals of format 2 written before the core had one state value: the rest row
    listed its fields one by one (the running subtask without its resend counter)."""
    world = World(office)
    world.submit(COFFEE)
    world.run(200)
    kept = world.task.pool.kept
    assert kept.running is not None
    old = msgspec.json.encode({
        "completed": kept.completed, "executed": kept.executed,
        "running": {"subtask": kept.running.subtask, "started_s": kept.running.started_s,
                    "expected_end_s": kept.running.expected_end_s},
        "started": kept.started, "schedule": kept.schedule, "solves": kept.solves, "orphan": None,
    })  # fmt: skip
    assert msgspec.json.decode(old, type=Kept) == msgspec.structs.replace(kept, tasks={})


def test_the_journal_writes_only_what_changed(tmp_path, office):
    world = World(office)
    journal = _journal(tmp_path)
    world.submit(COFFEE)
    world.submit(NOTE)
    assert journal.save(world.task.saved()) == 3  # two tasks and the rest
    assert journal.save(world.task.saved()) == 0
    world.task.cancel("t2-DeliverMessage", "changed my mind", world.now)
    assert journal.save(world.task.saved()) >= 1
    rows = sqlite3.connect(journal.path).execute("SELECT COUNT(*) FROM task").fetchone()[0]
    assert rows == 2


def test_a_journal_of_another_mission_is_moved_aside_not_mixed_in(tmp_path, office):
    world = World(office)
    old = _journal(tmp_path, epoch=EPOCH - 3600)
    world.submit(COFFEE)
    old.save(world.task.saved())
    old.close()
    new = _journal(tmp_path)
    assert new.archived is not None and new.archived.exists()
    assert new.load() is None
    # the old mission's tasks are still in the file set aside
    kept = Journal(new.archived, EPOCH - 3600).load()
    assert kept is not None and list(kept.tasks) == ["t1-DeliverDrink"]


def test_a_file_that_is_no_journal_is_refused_with_its_path(tmp_path):
    path = tmp_path / "task.sqlite"
    path.write_bytes(b"this is not a database, it is a shopping list" * 100)
    with pytest.raises(JournalError, match="task.sqlite"):
        Journal(path, EPOCH)


def test_the_journals_size_is_bounded_by_the_pool_not_by_the_history(tmp_path, office):
    """Weeks of tasks through a pool that keeps its newest FINISHED_KEPT finished ones: a task
    that leaves the pool leaves the journal, SQLite reuses the pages, the file stops growing."""
    from opportune.components.task.core import FINISHED_KEPT

    world = World(office)
    world.submit(COFFEE)
    base = world.task.saved()
    (held,) = base.tasks.values()
    journal = _journal(tmp_path)
    sizes = []
    done: list[str] = []
    step = 25  # tasks finished between two saves (a save per task would take a minute of fsyncs)
    for k in range(4 * FINISHED_KEPT // step):
        done += [f"t{k * step + j}-DeliverDrink" for j in range(step)]
        done = done[-FINISHED_KEPT:]  # what the pool keeps (core.py)
        tasks = {
            t: msgspec.structs.replace(held, task=msgspec.structs.replace(held.task, id=t), state="done")
            for t in done
        }
        journal.save(msgspec.structs.replace(base, tasks=tasks))
        if (k + 1) * step % FINISHED_KEPT == 0:
            sizes.append(journal.path.stat().st_size)
    rows = sqlite3.connect(journal.path).execute("SELECT COUNT(*) FROM task").fetchone()[0]
    assert rows == FINISHED_KEPT
    assert sizes[-1] <= sizes[1] * 1.05, sizes  # flat from the second pool's worth on
    assert sorted(_reopen(journal.path)) == sorted(done)
