"""The fleet's pure core (components/fleet/core.py): prices, ranks, assignments, moves, the owner's cancel.

Three robots are three sets of layer cores (tests/unit/cores.py) with the real scheduler called directly."""

from __future__ import annotations

import random

import pytest

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.fleet.core import (
    EARLY_KEPT,
    FINISHED_KEPT,
    OWNER_CANCEL,
    Deferred,
    Fleet,
    Forward,
    price,
    rank,
)
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.user.core import Faults
from opportune.components.verify.validator import validate
from opportune.schemas.common import Error
from opportune.schemas.fleet import RobotQuote
from opportune.schemas.requests import Accepted, Quote
from opportune.schemas.solve import GapReached, Infeasible, NoSolutionInTime, Optimal
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import TaskRequest
from tests.unit.cores import COFFEE, NOTE, OPTIONS, World

OFFICE = find_map("office")


STARTS = {"r1": "Home", "r2": "Lab", "r3": "MailRoom"}


def goto(room: str, owner: str = "Ann", end: int = 3600, priority: int = 1) -> TaskRequest:
    return TaskRequest(type="GoTo", owner=owner, latest_end_s=end, priority=priority, params={"room": room})


def robot_world(office, name: str) -> World:
    w = World(office)
    w.task = TaskLayer(office, name, OPTIONS)
    w.robot = SimRobot(office, name, STARTS[name])
    w.task.on_state(w.robot.state(0), 0)
    return w


def quote_on(world: World, name: str, task) -> RobotQuote:
    """What the fleet peer does over Zenoh: the task layer's quote, both solved."""
    quote = world.task.quote(task, world.now)
    assert isinstance(quote, Quote), quote
    return price(name, solve_request(quote.without), solve_request(quote.with_task))


# -- price and rank ---------------------------------------------------------------
# -- following a task -------------------------------------------------------------
def placed_on(fleet: Fleet, robot: str, request: TaskRequest = COFFEE, now: int = 0) -> str:
    task_id, task = fleet.new_task(request, now)
    assert not isinstance(task, Faults)
    fleet.assigned(task_id, robot, "t1-x", [], now)
    return task_id


def status(state: str, reason: str = "", task_id: str = "t1-x", t: int = 10) -> TaskStatus:
    return TaskStatus(task_id=task_id, state=state, t_s=t, reason=reason)  # type: ignore[arg-type]


def test_the_fleet_refuses_it_too():
    fleet = Fleet(["r1", "r2"], find_catalog(), OFFICE)
    request = TaskRequest(type="DeliverDrink", owner="Grace", latest_end_s=3600, params={"person": "Grace"})
    _, errors = fleet.new_task(request, 0)
    assert isinstance(errors, Faults) and errors[0].code == "cooldown_too_short"


def test_price_is_the_added_objective_or_why_not():
    assert price("r1", Optimal(objective=40), GapReached(objective=65)).cost == 25
    full = price("r1", Optimal(objective=40), Infeasible())
    assert full.cost is None and "no plan with the task" in full.detail and full.without == 40
    stuck = price("r1", NoSolutionInTime(), Optimal(objective=70))
    assert stuck.cost is None and "own pool has no plan" in stuck.detail


def test_rank_offers_the_lowest_cost_first_and_never_a_robot_that_cannot():
    quotes = [RobotQuote(robot="r1", cost=9), RobotQuote(robot="r2", cost=3), RobotQuote(robot="r3", cost=3),
              RobotQuote(robot="r4", detail="no answer")]  # fmt: skip
    robots = ["r1", "r2", "r3", "r4"]
    assert rank("cost", quotes, robots, random.Random(0)) == ["r2", "r3", "r1"]  # a tie: the one listed first
    assert rank("cost", quotes, ["r3", "r2", "r1"], random.Random(0)) == ["r3", "r2", "r1"]
    assert rank("cost", quotes, ["r1"], random.Random(0)) == ["r1"]  # only the candidates (a move's)


def test_rank_random_is_a_seeded_draw_of_every_candidate():
    robots = ["r1", "r2", "r3"]
    draws = [rank("random", [], robots, random.Random(7)) for _ in range(3)]
    assert draws[0] == draws[1] == draws[2] and sorted(draws[0]) == robots
    rng = random.Random(7)
    firsts = {rank("random", [], robots, rng)[0] for _ in range(60)}
    assert firsts == set(robots)  # every robot gets drawn first, in time


# -- a fleet of three core robots ------------------------------------------------------
def test_each_request_goes_to_the_cheapest_robot_and_every_chain_is_valid(office):
    robots = {name: robot_world(office, name) for name in STARTS}
    fleet = Fleet(list(robots), find_catalog(), office)
    placed: dict[str, str] = {}
    for request in (goto("Lab"), goto("MailRoom", "Bob"), COFFEE, goto("Office201", "Eve"), NOTE):
        task_id, task = fleet.new_task(request, 0)
        assert not isinstance(task, Faults), task
        quotes = [quote_on(w, name, task) for name, w in robots.items()]
        order = rank("cost", quotes, list(robots), random.Random(0))
        costs = {q.robot: q.cost for q in quotes if q.cost is not None}
        assert order[0] == min(costs, key=costs.__getitem__)
        answer = robots[order[0]].submit(request)
        assert isinstance(answer, Accepted)
        assignment, _ = fleet.assigned(task_id, order[0], answer.task_id, quotes, 0)
        assert assignment.action == "assign" and assignment.robot == order[0]
        placed[task_id] = order[0]
    # the errands near each robot's start went to that robot
    assert placed["f1-GoTo"] == "r2" and placed["f2-GoTo"] == "r3"
    assert len(set(placed.values())) == 3
    for name, w in robots.items():
        w.run(3700)
        assert {p.state for p in w.task.task_pool(w.now).tasks} == {"done"}, name
        start = RobotState(location=STARTS[name])
        assert validate(w.all_subtasks(), office, start, 0, w.task.pool.kept.executed) == [], name


def test_statuses_of_a_robot_become_the_fleets_and_early_ones_wait(office):
    fleet = Fleet(["r1", "r2"], find_catalog(), office)
    task_id, task = fleet.new_task(COFFEE, 0)
    assert fleet.on_status("r1", status("accepted"), 0) == ([], None)  # before the robot's reply
    _, statuses = fleet.assigned(task_id, "r1", "t1-x", [], 0)
    assert [(s.task_id, s.state) for s in statuses] == [(task_id, "accepted")]
    out, move = fleet.on_status("r1", status("scheduled"), 5)
    assert move is None and [s.state for s in out] == ["scheduled"]
    assert fleet.on_status("r1", status("scheduled"), 6) == ([], None)  # unchanged: nothing again
    assert fleet.on_status("r2", status("done"), 7) == ([], None)  # another robot's t1-x is not ours


def test_a_task_its_robot_gives_up_moves_and_never_back(office):
    fleet = Fleet(["r1", "r2", "r3"], find_catalog(), office, max_moves=2)
    task_id = placed_on(fleet, "r1", goto("Lab"))
    out, move = fleet.on_status("r1", status("cancelled", "no schedule can hold it: path blocked"), 100)
    assert out == [] and move is not None  # the owner does not see a cancel: the task moves
    assert move.candidates == ("r2", "r3") and "r1 cancelled it (no schedule" in move.reason
    assignment, statuses = fleet.assigned(task_id, "r2", "t4-GoTo", [], 101)
    assert assignment.action == "move" and assignment.from_robot == "r1" and assignment.robot == "r2"
    assert statuses[0].state == "accepted" and statuses[0].reason.startswith("moved from r1")
    assert fleet.on_status("r1", status("cancelled", "late word"), 102) == ([], None)  # r1 is out of it
    out, _ = fleet.on_status("r2", status("scheduled", task_id="t4-GoTo"), 103)
    assert out[0].reason.startswith("moved from r1")  # the move stays the reason until the robot gives one
    _, move = fleet.on_status("r2", status("cancelled", "repair", task_id="t4-GoTo"), 104)
    assert move is not None and move.candidates == ("r3",)  # neither r1 nor r2 again
    fleet.assigned(task_id, "r3", "t9-GoTo", [], 105)
    out, move = fleet.on_status("r3", status("cancelled", "repair", task_id="t9-GoTo"), 106)
    assert move is None and out[0].state == "cancelled"  # nobody left: the cancel stands


def test_no_move_after_the_owners_cancel_or_the_window(office):
    fleet = Fleet(["r1", "r2"], find_catalog(), office)
    mine = placed_on(fleet, "r1", goto("Lab", end=600))
    out, move = fleet.on_status("r1", status("cancelled", OWNER_CANCEL), 10)
    assert move is None and out[0].state == "cancelled"
    fleet = Fleet(["r1", "r2"], find_catalog(), office)
    late = placed_on(fleet, "r1", goto("Lab", end=600))
    assert fleet.cancel(late) == Forward("r1", "t1-x")  # forwarded, with the caller's own reason
    _, move = fleet.on_status("r1", status("cancelled", "from the command line"), 10)
    assert move is None
    fleet = Fleet(["r1", "r2"], find_catalog(), office)
    over = placed_on(fleet, "r1", goto("Lab", end=600))
    _, move = fleet.on_status("r1", status("cancelled", "repair"), 600)  # its window is over
    assert move is None
    over_refused, unknown_refused = fleet.cancel(over), fleet.cancel("f99-GoTo")
    assert isinstance(over_refused, Error) and over_refused.code == "task_over"
    assert isinstance(unknown_refused, Error) and unknown_refused.code == "unknown_task"
    assert mine == "f1-GoTo"


def test_the_owners_cancel_of_a_task_being_moved_waits_for_where_it_lands(office):
    fleet = Fleet(["r1", "r2"], find_catalog(), office)
    task_id = placed_on(fleet, "r1", goto("Lab"))
    _, move = fleet.on_status("r1", status("cancelled", "no schedule can hold it"), 100)
    assert move is not None
    assert fleet.cancel(task_id) == Deferred()  # no robot holds it now
    fleet.assigned(task_id, "r2", "t4-GoTo", [], 101)
    assert fleet.cancel(task_id) == Forward("r2", "t4-GoTo")  # once it has landed


def test_a_task_nobody_takes(office):
    fleet = Fleet(["r1", "r2"], find_catalog(), office)
    task_id, _ = fleet.new_task(COFFEE, 0)
    quotes = [RobotQuote(robot="r1", detail="no plan with the task (infeasible)")]
    assignment, statuses = fleet.unassigned(task_id, quotes, "r1: no plan", 3)
    assert assignment.action == "reject" and assignment.quotes == quotes
    assert statuses[0].state == "rejected" and "r1: no plan" in statuses[0].reason
    moved = placed_on(fleet, "r1")
    _, move = fleet.on_status("r1", status("cancelled", "coffee stolen"), 50)
    assert move is not None
    assignment, statuses = fleet.unassigned(moved, [], "r2: no plan", 51)
    assert assignment.action == "drop" and assignment.from_robot == "r1"
    assert statuses[0].state == "cancelled" and "coffee stolen" in statuses[0].reason
    assert "no other robot could take it: r2: no plan" in statuses[0].reason


@pytest.mark.parametrize(
    ("request_", "code"),
    [
        (TaskRequest(type="Teleport", owner="A", latest_end_s=60), "unknown_task_type"),
        (TaskRequest(type="GoTo", owner="A", latest_end_s=600, params={"room": "Mars"}), "unknown_location"),
        (goto("Lab", end=50), "window_over"),
    ],
)
def test_a_bad_request_is_refused_before_any_robot_sees_it(office, request_, code):
    fleet = Fleet(["r1"], find_catalog(), office)
    task_id, errors = fleet.new_task(request_, 100)
    assert isinstance(errors, Faults) and errors[0].code == code
    status = fleet.rejected(task_id, errors, 100, request_)[0]
    assert status.state == "rejected" and task_id not in fleet.tasks
    # kept whole: the request as asked, the code and the place of each fault, in the status and the
    # fleet's history (its snapshot's rejected requests)
    assert status.request == request_ and [e.code for e in status.errors] == [code]
    kept = fleet.snapshot("fleet", 120).rejected
    assert [(k.task_id, k.request, k.errors, k.t_s) for k in kept] == [(task_id, request_, list(errors), 100)]


def test_a_fleet_that_runs_for_weeks_keeps_its_newest_finished_tasks_not_its_history(office):
    fleet = Fleet(["r1", "r2"], find_catalog(), office)
    first = None
    for k in range(FINISHED_KEPT + 300):
        robot, rid = ("r1", "r2")[k % 2], f"t{k}-GoTo"
        task_id, task = fleet.new_task(goto("Lab", end=3600 + k), k)
        assert not isinstance(task, Faults)
        fleet.hand_off_id("fleet", task_id)
        fleet.assigned(task_id, robot, rid, [], k)
        fleet.on_status(robot, TaskStatus(task_id=rid, state="done", t_s=k), k)
        first = first or task_id
    open_id, _ = fleet.new_task(goto("Lab"), 900)  # one not over stays whatever comes after it
    fleet.assigned(open_id, "r1", "t-open", [], 900)
    for k in range(FINISHED_KEPT, FINISHED_KEPT + 200):  # as many more finished
        task_id, _ = fleet.new_task(goto("Lab", end=3600 + k), k)
        fleet.assigned(task_id, "r2", f"u{k}", [], k)
        fleet.on_status("r2", TaskStatus(task_id=f"u{k}", state="cancelled", t_s=k, reason=OWNER_CANCEL), k)
    assert len(fleet.tasks) == FINISHED_KEPT + 1 and open_id in fleet.tasks
    assert len(fleet.by_robot) == FINISHED_KEPT + 1 and len(fleet.handed) <= FINISHED_KEPT
    assert len(fleet.snapshot("fleet", 1000).pool.tasks) == FINISHED_KEPT + 1
    assert first is not None and isinstance(fleet.cancel(first), Error) and first not in fleet.tasks
    out, _ = fleet.on_status("r1", TaskStatus(task_id="t-open", state="running", t_s=1000), 1000)
    assert [(s.task_id, s.state) for s in out] == [(open_id, "running")]  # still followed


def test_statuses_of_tasks_never_ours_do_not_crowd_out_an_early_one(office):
    fleet = Fleet(["r1"], find_catalog(), office)
    for k in range(EARLY_KEPT + 50):  # submitted to the robot directly, never the fleet's
        fleet.on_status("r1", TaskStatus(task_id=f"direct{k}", state="done", t_s=k), k)
    assert len(fleet.early) == EARLY_KEPT
    task_id, task = fleet.new_task(goto("Lab", end=7200), 2000)
    assert not isinstance(task, Faults)
    fleet.on_status("r1", status("accepted"), 2000)  # before the robot's reply, as ever
    _, statuses = fleet.assigned(task_id, "r1", "t1-x", [], 2000)
    assert [(s.task_id, s.state) for s in statuses] == [(task_id, "accepted")]
