"""The task layer's journal and its behaviour when the peers below it come and go.

Pure cores and a real SQLite file: the peers' Zenoh side is in
tests/integration/test_task_restart.py.
"""

from __future__ import annotations

import sqlite3

import msgspec
import pytest

from opportune.components.scheduler import solve_request
from opportune.components.task.core import TaskLayer
from opportune.components.task.held import Kept
from opportune.components.task.journal import Journal, JournalError
from opportune.components.verify.validator import validate
from opportune.schemas.commands import StartSubtask
from opportune.schemas.events import Failure
from opportune.schemas.requests import Accepted
from opportune.schemas.solve import SolveReply
from opportune.schemas.state import RobotState
from tests.unit.cores import COFFEE, NOTE, OPTIONS, World

EPOCH = 1_800_000_000.5


def _journal(tmp_path, epoch=EPOCH) -> Journal:
    return Journal(tmp_path / "task.sqlite", epoch)


def _restarted(world: World, journal: Journal) -> TaskLayer:
    """A new task layer, as after a SIGKILL: only what the journal kept."""
    saved = Journal(journal.path, journal.epoch).load()
    assert saved is not None
    fresh = TaskLayer(world.map, "r", OPTIONS)
    fresh.restore(saved, world.now)
    return fresh


def _answer(world: World, out) -> None:
    """The scheduler answers a solve the test took from ``step`` (as the peer's worker would)."""
    if out.solve is not None:
        world.task.on_solve_reply(solve_request(out.solve), world.now)


def test_a_restarted_task_layer_has_every_task_in_its_last_state(tmp_path, office):
    world = World(office)
    journal = _journal(tmp_path)
    assert isinstance(world.submit(COFFEE), Accepted)
    assert isinstance(world.submit(NOTE), Accepted)
    journal.save(world.task.saved())
    world.run(200)  # the coffee is under way
    journal.save(world.task.saved())
    assert world.task.running is not None

    fresh = _restarted(world, journal)
    assert fresh.pool(world.now) == world.task.pool(world.now)
    assert fresh.schedule == world.task.schedule
    assert fresh.kept.completed == world.task.kept.completed
    assert fresh.running == world.task.running
    assert fresh.solves == world.task.solves
    # and it goes on: the robot finishes the running subtask, then every task is done
    world.task = fresh
    world.run(3000)
    assert {p.state for p in fresh.pool(world.now).tasks} == {"done"}
    assert validate(world.all_subtasks(), office, RobotState(location="Home"), 0, fresh.executed) == []


def test_the_journal_saves_the_cores_state_and_a_restart_decodes_the_same_value(tmp_path, office):
    world = World(office)
    journal = _journal(tmp_path)
    world.submit(COFFEE)
    world.submit(NOTE)
    world.run(500)  # a subtask running, one done, a schedule, solves counted
    assert world.task.running is not None and world.task.kept.completed
    journal.save(world.task.saved())
    loaded = Journal(journal.path, journal.epoch).load()
    assert loaded == world.task.kept  # resuming is decoding: the very value the core holds
    fresh = _restarted(world, journal)
    assert fresh.kept == world.task.kept
    # the saved value is a copy: what the core does next does not change what is on disk
    saved = world.task.saved()
    world.run(3000)
    assert saved == loaded and saved != world.task.kept


def test_a_rest_row_in_the_layout_before_the_state_value_still_decodes(office):
    """Journals of format 2 written before the core had one state value: the rest row
    listed its fields one by one (the running subtask without its resend counter)."""
    world = World(office)
    world.submit(COFFEE)
    world.run(200)
    kept = world.task.kept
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


def test_no_solve_is_sent_while_the_scheduler_is_gone_and_one_when_it_is_back(office):
    world = World(office)
    world.task.on_scheduler(False, 0)
    world.submit(COFFEE)
    out = world.task.step(0)
    assert out.solve is None
    assert [d.action for d in out.decisions] == ["keep"]
    assert "scheduler is gone" in out.decisions[0].reason
    world.task.on_scheduler(True, 5)
    assert world.task.step(5).solve is not None


def test_the_schedule_in_force_is_followed_while_the_scheduler_is_gone(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(5)  # scheduled
    world.task.on_scheduler(False, world.now)
    world.submit(NOTE)  # accepted, waits for a scheduler
    world.run(1000)
    pool = {p.task.id: p.state for p in world.task.pool(world.now).tasks}
    assert pool == {"t1-DeliverDrink": "done", "t2-DeliverMessage": "accepted"}


def test_the_subtask_layer_gone_fails_the_running_subtask_which_is_done_again(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(30)
    running = world.task.running
    assert running is not None
    world.task.on_robot(False, world.now)
    out = world.task.step(world.now)
    assert [type(e) for e in out.events] == [Failure]
    assert out.events[0].parameter == "subtask_layer" and out.events[0].task_id == running.subtask.task_id
    assert [(d.action, d.subtask_id) for d in out.decisions] == [("redo", running.subtask.id)]
    assert not [c for c in out.commands if isinstance(c, StartSubtask)]
    _answer(world, out)
    # a new robot (restarted: it knows nothing of the old command) comes back at Home
    from opportune.components.subtask.robot import SimRobot

    world.robot = SimRobot(office, "r", "Home")
    world.task.on_robot(True, world.now)
    world.task.on_state(world.robot.state(world.now), world.now)
    world.run(world.now + 1200)
    coffee = world.pooled("t1-DeliverDrink")
    assert coffee.state == "done"
    executed = [e.subtask_id for e in world.task.executed]
    assert executed.count(running.subtask.id) == 1  # done once, after the robot was back


def test_a_robot_out_of_reach_that_still_runs_its_subtask_is_taken_as_it_is(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(30)
    running = world.task.running
    assert running is not None
    world.task.on_robot(False, world.now)  # a link cut: the robot goes on by itself
    _answer(world, world.task.step(world.now))
    for _ in range(20):
        world.now += 1
        world.robot.advance(world.now)
    world.task.on_robot(True, world.now)
    world.task.on_state(world.robot.state(world.now), world.now)
    assert world.task.running is not None and world.task.running.subtask.id == running.subtask.id
    world.run(world.now + 1200)
    assert world.pooled("t1-DeliverDrink").state == "done"
    assert [e.subtask_id for e in world.task.executed].count(running.subtask.id) == 1


def test_no_schedule_within_the_time_limit_keeps_the_schedule_in_force(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(5)
    before = world.task.schedule
    world.submit(NOTE)
    out = world.task.step(world.now)
    assert out.solve is not None
    timed_out = SolveReply(request_id=out.solve.request_id, solution_type="time_limit_no_solution",
                           now_s=world.now)  # fmt: skip
    world.task.on_solve_reply(timed_out, world.now)
    out = world.task.step(world.now)
    assert world.task.work.repair is None  # nothing cancelled for want of time
    assert [d.action for d in out.decisions] == ["keep"]
    assert world.task.schedule.entries == before.entries
    note = world.pooled("t2-DeliverMessage")
    assert note.state == "accepted" and "time limit" in note.reason
    # the next change asks again, and then it is scheduled
    world.task.on_state(msgspec.structs.replace(world.robot.state(world.now), vip_present=True), world.now)
    out = world.task.step(world.now)
    assert out.solve is not None
    world.task.on_solve_reply(solve_request(out.solve), world.now)
    assert world.pooled("t2-DeliverMessage").state == "scheduled"


def test_a_full_pool_rejects_a_request_at_once_and_says_why(office):
    world = World(office)
    world.task = TaskLayer(office, "r", OPTIONS, max_active=2)
    world.task.on_state(world.robot.state(0), 0)
    assert isinstance(world.submit(COFFEE), Accepted)
    assert isinstance(world.submit(NOTE), Accepted)
    third = world.submit(msgspec.structs.replace(NOTE, owner="Dave"))
    assert not isinstance(third, Accepted)
    assert third.errors[0].code == "pool_full" and "at most 2" in third.errors[0].detail
    assert len(world.task.tasks) == 2  # nothing changed
    world.task.cancel("t2-DeliverMessage", "", world.now)  # a place is free again
    assert isinstance(world.submit(msgspec.structs.replace(NOTE, owner="Erin")), Accepted)


def test_the_oldest_finished_tasks_leave_the_pool_and_the_journal(tmp_path, office, monkeypatch):
    from opportune.components.task import core

    monkeypatch.setattr(core, "FINISHED_KEPT", 1)
    world = World(office)
    journal = _journal(tmp_path)
    world.submit(COFFEE)
    world.submit(NOTE)
    world.submit(msgspec.structs.replace(NOTE, owner="Dave"))
    world.task.cancel("t2-DeliverMessage", "first", 1)
    world.task.cancel("t3-DeliverMessage", "second", 2)
    journal.save(world.task.saved())
    world.task.step(3)
    assert set(world.task.tasks) == {"t1-DeliverDrink", "t3-DeliverMessage"}  # the newest finished stays
    journal.save(world.task.saved())
    ids = [r[0] for r in sqlite3.connect(journal.path).execute("SELECT id FROM task ORDER BY seq")]
    assert ids == ["t1-DeliverDrink", "t3-DeliverMessage"]


def test_back_from_a_cut_the_reschedule_waits_for_the_robots_first_state(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(30)
    world.task.on_robot(False, world.now)
    _answer(world, world.task.step(world.now))
    for _ in range(20):  # the robot goes on out of reach
        world.now += 1
        world.robot.advance(world.now)
    world.task.on_robot(True, world.now)
    assert world.task.step(world.now).solve is None  # not from the state of before the cut
    world.task.on_state(world.robot.state(world.now), world.now)
    out = world.task.step(world.now)
    assert out.solve is not None and out.solve.state.location == world.robot.state(world.now).location
