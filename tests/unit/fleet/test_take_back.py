"""A restarted fleet takes its tasks back from its robots' pools (issue 25): each task a
hand-off of its own made (``<fleet>.<task>.<n>``) is followed again, under its fleet id, on the
robot that holds its latest hand-off; new ids count on past the highest seen, so none is used
twice; a hand-off seen again is answered with the first task (the robot's own exactly once)."""

from __future__ import annotations

import msgspec

from opportune.components.fleet.core import Fleet, Forward
from opportune.components.fleet.recovery import RESTART_GAP, hand_off_of
from opportune.components.user.core import Faults
from opportune.components.user.once import Again, New
from opportune.schemas.requests import Accepted
from tests.unit.cores import COFFEE, NOTE
from tests.unit.fleet.test_core import goto, robot_world, status
from tests.unit.fleet.test_exactly_once import _active, _hand


def _placed(fleet: Fleet, world, name: str, request, now: int = 0) -> tuple[str, str]:
    """A request the fleet places on ``world``: (its fleet id, its id there)."""
    task_id, _ = fleet.new_task(request, now)
    took = _hand(world, request, fleet.hand_off_id("fl", task_id))
    assert isinstance(took, Accepted)
    fleet.assigned(task_id, name, took.task_id, [], now)
    return task_id, took.task_id


def test_a_hand_off_id_names_its_fleet_task_and_its_moves():
    assert hand_off_of("fl", "fl.f12-GoTo.1") == ("f12-GoTo", 1)
    assert hand_off_of("fl", "fl.f3-DeliverDrink.0") == ("f3-DeliverDrink", 0)
    for not_ours in ("other.f12-GoTo.1", "fl.f12-GoTo", "fl.t3-GoTo.0", "fl.f12-GoTo.x", None, "client-1"):
        assert hand_off_of("fl", not_ours) is None, not_ours


def test_a_restarted_fleet_takes_back_its_tasks_their_robots_and_states(office):
    r1, r2 = robot_world(office, "r1"), robot_world(office, "r2")
    before = Fleet(["r1", "r2"], r1.user.catalog, office)
    coffee, coffee_there = _placed(before, r1, "r1", COFFEE)
    note, note_there = _placed(before, r2, "r2", NOTE)
    r2.task.cancel(note_there, "cancelled by its owner", 5)
    _hand(r1, goto("Lab", owner="Zed"), "someone-elses-id")  # not the fleet's: not taken back
    # the fleet is killed; a new one reads both pools
    fleet = Fleet(["r1", "r2"], r1.user.catalog, office)
    said = fleet.take_back("fl", "r1", r1.task.task_pool(10).tasks, 10)
    said += fleet.take_back("fl", "r2", r2.task.task_pool(10).tasks, 10)
    assert sorted(fleet.tasks) == sorted([coffee, note])
    assert {s.task_id: s.state for s in said} == {coffee: "accepted", note: "cancelled"}
    ft = fleet.tasks[coffee]
    assert (ft.robot, ft.robot_task_id, ft.request, ft.task.id) == ("r1", coffee_there, COFFEE, coffee)
    assert fleet.tasks[note].owner_cancelled
    # its statuses flow on, the owner's cancel reaches its robot, a task over stays over
    out, move = fleet.on_status("r1", status("scheduled", task_id=coffee_there, t=12), 12)
    assert [s.state for s in out] == ["scheduled"] and out[0].task_id == coffee and move is None
    assert fleet.cancel(coffee) == Forward("r1", coffee_there)
    assert fleet.cancel(note).code == "task_over"  # type: ignore[union-attr]
    # and its snapshot (opportune status --robot fl) shows them
    shown = {p.task.id: p.state for p in fleet.snapshot("fl", 12).pool.tasks}
    assert shown == {coffee: "scheduled", note: "cancelled"}


def test_ids_count_on_past_the_highest_so_none_is_told_twice(office):
    r1 = robot_world(office, "r1")
    before = Fleet(["r1"], r1.user.catalog, office)
    placed = [_placed(before, r1, "r1", goto(room, owner=f"O{k}"))[0] for k, room in enumerate(("Lab", "Kitchen"))]
    refused, _ = before.new_task(goto("Lab", owner="Late"), 0)  # refused after the last placed: in no pool
    before.rejected(refused, [], 0, goto("Lab", owner="Late"))
    fleet = Fleet(["r1"], r1.user.catalog, office)
    fleet.take_back("fl", "r1", r1.task.task_pool(0).tasks, 0)
    new_id, _ = fleet.new_task(goto("Lab", owner="New"), 0)
    assert placed == ["f1-GoTo", "f2-GoTo"] and refused == "f3-GoTo"
    assert new_id == f"f{2 + RESTART_GAP + 1}-GoTo"
    assert new_id not in (*placed, refused)
    assert fleet.hand_off_id("fl", new_id) != before.hand_off_id("fl", placed[0])
    # a fleet that starts with empty pools numbers from f1
    empty = Fleet(["r1"], r1.user.catalog, office)
    empty.take_back("fl", "r1", [], 0)
    assert empty.new_task(goto("Lab"), 0)[0] == "f1-GoTo"


def test_a_hand_off_seen_again_is_answered_with_the_first_task(office):
    r1 = robot_world(office, "r1")
    before = Fleet(["r1"], r1.user.catalog, office)
    task_id, there = _placed(before, r1, "r1", COFFEE)
    fleet = Fleet(["r1"], r1.user.catalog, office)
    fleet.take_back("fl", "r1", r1.task.task_pool(0).tasks, 0)
    hand_off = fleet.hand_off_id("fl", task_id)  # the same id: the robot answers it with the first task
    assert hand_off == "fl.f1-DeliverDrink.0" and fleet.handed[hand_off] == task_id
    assert _hand(r1, COFFEE, hand_off) == Accepted(task_id=there)
    assert _active(r1) == [there]
    # reading the same pool again changes nothing and publishes nothing new
    assert fleet.take_back("fl", "r1", r1.task.task_pool(0).tasks, 0) == []
    assert list(fleet.tasks) == [task_id] and fleet.by_robot == {("r1", there): task_id}


def test_a_clients_request_id_seen_again_after_the_restart_is_answered_with_the_first_task(office):
    r1 = robot_world(office, "r1")
    before = Fleet(["r1"], r1.user.catalog, office)
    task_id, _ = before.new_task(COFFEE, 0, None, "client-7")
    assert before.tasks[task_id].client_request_id == "client-7"
    made, task = r1.user.new_task(COFFEE, 0, before.hand_off_id("fl", task_id), None, "client-7")
    assert not isinstance(task, Faults) and task.client_request_id == "client-7"  # the robot's task keeps it
    assert isinstance(r1.task.add(task, 0), Accepted)
    fleet = Fleet(["r1"], r1.user.catalog, office)
    fleet.take_back("fl", "r1", r1.task.task_pool(0).tasks, 0)
    # the client's retry, whose first answer the dead fleet never gave: the first task, nothing made
    assert fleet.once.arrive("client-7", COFFEE, "retry") == Again(Accepted(task_id=task_id, robot="r1"))
    reused = fleet.once.arrive("client-7", NOTE, "another")
    assert isinstance(reused, Again) and reused.answer.errors[0].code == "reused_request_id"  # type: ignore[union-attr]
    assert fleet.once.arrive("client-8", COFFEE, "new") == New()
    assert list(fleet.tasks) == [task_id]


def test_a_moved_task_is_followed_where_its_latest_hand_off_went(office):
    r1, r2 = robot_world(office, "r1"), robot_world(office, "r2")
    before = Fleet(["r1", "r2", "r3"], r1.user.catalog, office)
    task_id, on_r1 = _placed(before, r1, "r1", COFFEE)
    r1.task.cancel(on_r1, "the pool changed", 3)  # r1 gave it up: moved to r2
    _, move = before.on_status("r1", status("cancelled", "the pool changed", task_id=on_r1), 3)
    assert move is not None
    on_r2 = _hand(r2, COFFEE, before.hand_off_id("fl", task_id))
    assert isinstance(on_r2, Accepted) and before.hand_off_id("fl", task_id).endswith(".1")
    fleet = Fleet(["r1", "r2", "r3"], r1.user.catalog, office)
    # r2 read first, then r1 (its older, cancelled copy): r2's stands either way
    fleet.take_back("fl", "r2", r2.task.task_pool(5).tasks, 5)
    fleet.take_back("fl", "r1", r1.task.task_pool(5).tasks, 5)
    ft = fleet.tasks[task_id]
    assert (ft.robot, ft.robot_task_id, ft.given_up_by, ft.status.state) == ("r2", on_r2.task_id, ["r1"], "accepted")  # type: ignore[union-attr]
    # what r1 still says of its cancelled copy moves nothing
    assert fleet.on_status("r1", status("cancelled", "the pool changed", task_id=on_r1), 6) == ([], None)
    # if r2 gives it up now, it may go to r3 only: never back to r1
    out, move = fleet.on_status("r2", status("cancelled", "the pool changed", task_id=on_r2.task_id), 7)
    assert move is not None and move.candidates == ("r3",)


def test_a_silent_robots_copy_of_the_same_hand_off_is_a_stray_after_the_restart(office):
    r1, r2 = robot_world(office, "r1"), robot_world(office, "r2")
    before = Fleet(["r1", "r2"], r1.user.catalog, office)
    task_id, _ = before.new_task(COFFEE, 0)
    hand_off = before.hand_off_id("fl", task_id)
    _hand(r1, COFFEE, hand_off)  # r1 took it silently; the fleet went on to r2 ...
    r2.now = 4
    took = _hand(r2, COFFEE, hand_off)  # ... which took it later, and was told so
    assert isinstance(took, Accepted)
    fleet = Fleet(["r1", "r2"], r1.user.catalog, office)
    fleet.take_back("fl", "r1", r1.task.task_pool(5).tasks, 5)
    fleet.take_back("fl", "r2", r2.task.task_pool(5).tasks, 5)
    assert fleet.tasks[task_id].robot == "r2"  # the copy taken last
    (stray,) = fleet.strays("r1", r1.task.task_pool(5).tasks)
    assert stray[1] == f"the fleet placed {task_id} on r2 after r1 did not answer its hand-off"
    assert fleet.strays("r2", r2.task.task_pool(5).tasks) == []


def test_a_task_made_since_the_restart_is_not_taken_back_from_a_stale_copy(office):
    r1 = robot_world(office, "r1")
    fleet = Fleet(["r1"], r1.user.catalog, office)
    task_id, there = _placed(fleet, r1, "r1", COFFEE)
    stale = msgspec.structs.replace(r1.task.task_pool(0).tasks[0], state="cancelled")
    assert fleet.take_back("fl", "r1", [stale], 0) == []
    assert fleet.tasks[task_id].status is None or fleet.tasks[task_id].status.state != "cancelled"  # type: ignore[union-attr]


def test_a_task_its_robot_gave_up_while_the_fleet_was_down_stays_cancelled(office):
    r1 = robot_world(office, "r1")
    before = Fleet(["r1", "r2"], r1.user.catalog, office)
    task_id, there = _placed(before, r1, "r1", COFFEE)
    r1.task.cancel(there, "the pool changed", 5)  # given up while no fleet heard it
    fleet = Fleet(["r1", "r2"], r1.user.catalog, office)
    (said,) = fleet.take_back("fl", "r1", r1.task.task_pool(6).tasks, 6)
    assert (said.task_id, said.state, said.reason) == (task_id, "cancelled", "the pool changed")
    # r1 says it again (its pool read once more when it is reachable): no move, nothing new
    assert fleet.on_status("r1", status("cancelled", "the pool changed", task_id=there, t=5), 7) == ([], None)


def test_a_retry_answered_while_its_robot_was_not_read_leaves_one_task_for_the_request(office):
    r1, r2 = robot_world(office, "r1"), robot_world(office, "r2")
    before = Fleet(["r1", "r2"], r1.user.catalog, office)
    first, _ = before.new_task(COFFEE, 0, None, "c-9")
    _, task = r2.user.new_task(COFFEE, 0, before.hand_off_id("fl", first), None, "c-9")
    assert not isinstance(task, Faults) and isinstance(r2.task.add(task, 0), Accepted)
    # restarted; r2 does not answer in time; the client's retry of c-9 makes a task on r1
    fleet = Fleet(["r1", "r2"], r1.user.catalog, office)
    fleet.take_back("fl", "r1", r1.task.task_pool(1).tasks, 1)
    fleet.skip_ahead()  # r2 not read in time: its ids are not known, new ones count past the gap
    assert fleet.once.arrive("c-9", COFFEE, "retry") == New()
    second, _ = fleet.new_task(COFFEE, 1, None, "c-9")
    assert second == f"f{RESTART_GAP + 1}-DeliverDrink"
    _, again = r1.user.new_task(COFFEE, 1, fleet.hand_off_id("fl", second), None, "c-9")
    assert not isinstance(again, Faults) and isinstance(took := r1.task.add(again, 1), Accepted)
    fleet.assigned(second, "r1", took.task_id, [], 1)
    fleet.once.answered("c-9", Accepted(task_id=second, robot="r1"), "retry")
    # r2 is read at last: its copy of the first is cancelled there, the retry's answer stands
    fleet.take_back("fl", "r2", r2.task.task_pool(2).tasks, 2)
    assert fleet.tasks[first].superseded_by == second
    ((there, why),) = fleet.strays("r2", r2.task.task_pool(2).tasks)
    assert there == task.id and why.startswith(f"a retry of request id c-9 made {second}")
    assert fleet.once.arrive("c-9", COFFEE, "later") == Again(Accepted(task_id=second, robot="r1"))
    r2.task.cancel(there, why, 3)
    out, move = fleet.on_status("r2", status("cancelled", why, task_id=there, t=3), 3)
    assert move is None and [(s.task_id, s.state) for s in out] == [(first, "cancelled")]
    assert fleet.strays("r2", r2.task.task_pool(3).tasks) == [] and fleet.strays("r1", r1.task.task_pool(3).tasks) == []
