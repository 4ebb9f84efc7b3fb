"""The task layer's save path when saves fail (issue 14), on the pure core.

SQLite's own limit on the file's size (``PRAGMA max_page_count``) makes a real
``database or disk is full`` here; tests/integration/test_full_disk.py fills
a real filesystem under the running peers."""

from __future__ import annotations

import logging

import msgspec

from opportune.components.task.core import TaskLayer
from opportune.components.task.journal import Journal
from opportune.components.task.storage import STORAGE_UNAVAILABLE, Storage
from opportune.schemas.requests import Accepted
from tests.unit.cores import NOTE, OPTIONS, World

EPOCH = 1_800_000_000.75


def _cap(journal: Journal) -> None:
    """No more pages than the file has now: the next save that needs one fails."""
    pages = journal.db.execute("PRAGMA page_count").fetchone()[0]
    journal.db.execute(f"PRAGMA max_page_count = {pages}")


def _uncap(journal: Journal) -> None:
    journal.db.execute("PRAGMA max_page_count = 1073741823")


def _ids(core: TaskLayer, now: int) -> list[tuple[str, str]]:
    return [(p.task.id, p.state) for p in core.task_pool(now).tasks]


def test_a_failed_save_leaves_the_core_and_the_file_as_before(tmp_path, office):
    world = World(office)
    journal = Journal(tmp_path / "task.sqlite", EPOCH)
    storage = Storage(journal, None)
    for owner in ("Ann", "Ben"):
        assert isinstance(world.submit(msgspec.structs.replace(NOTE, owner=owner)), Accepted)
    assert storage.save(world.task.saved()) is None
    before = _ids(world.task, world.now)

    _cap(journal)
    for k in range(8):  # more than a page of new rows
        assert isinstance(world.submit(msgspec.structs.replace(NOTE, owner=f"Late{k}")), Accepted)
    failed = storage.save(world.task.saved())
    assert failed is not None and "full" in failed
    assert storage.down
    error = storage.error(failed)
    assert error.code == STORAGE_UNAVAILABLE and error.where == str(journal.path)

    world.task = storage.rolled_back(TaskLayer(office, "r", OPTIONS), world.task, world.now)
    assert _ids(world.task, world.now) == before  # the refused tasks are nowhere
    kept = Journal(journal.path, EPOCH).load()
    assert kept is not None and list(kept.tasks) == [t for t, _ in before]

    _uncap(journal)  # room again: the next change is saved and the outage is over
    assert isinstance(world.submit(msgspec.structs.replace(NOTE, owner="Cy")), Accepted)
    assert storage.save(world.task.saved()) is None
    assert not storage.down
    saved = Journal(journal.path, EPOCH).load()
    assert list(saved.tasks) == [*(t for t, _ in before), "t11-DeliverMessage"]


def test_failing_saves_are_logged_once_not_once_each(tmp_path, office, caplog):
    world = World(office)
    journal = Journal(tmp_path / "task.sqlite", EPOCH)
    storage = Storage(journal, None, report_s=3600)
    assert storage.save(world.task.saved()) is None
    _cap(journal)
    caplog.set_level(logging.INFO, logger="opportune.task")
    for k in range(20):
        world.submit(msgspec.structs.replace(NOTE, owner=f"Owner{k}"))
        if storage.save(world.task.saved()) is not None:
            world.task = storage.rolled_back(TaskLayer(office, "r", OPTIONS), world.task, world.now)
    assert storage.down and storage.outage is not None and storage.outage.failed >= 10
    lines = [r for r in caplog.records if r.name == "opportune.task"]
    assert len(lines) == 1 and lines[0].levelno == logging.ERROR and not lines[0].exc_info
    assert "cannot save the journal" in lines[0].getMessage()
    _uncap(journal)
    world.submit(msgspec.structs.replace(NOTE, owner="Back"))
    assert storage.save(world.task.saved()) is None
    assert "saved again" in caplog.records[-1].getMessage()
