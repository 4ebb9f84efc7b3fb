"""The fleet's pure core, and the task layer's quote it relies on, without Zenoh.

Three robots are three sets of layer cores (test_layers_core.World) with the
real scheduler called directly; the fleet core prices each request on each,
gives it to the cheapest, and the robots' executed chains must pass the
independent validator."""

from __future__ import annotations

import copy
import random

import msgspec
import pytest

from opportune.components.domain.catalog import find_catalog
from opportune.components.fleet.core import OWNER_CANCEL, Deferred, Fleet, Forward, price, rank
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.task.monitor import TIMEOUT_GRACE_S
from opportune.components.user.core import Faults
from opportune.components.verify.validator import validate, validate_reply
from opportune.schemas.fleet import RobotQuote
from opportune.schemas.requests import Accepted, Quote, Rejected
from opportune.schemas.solve import SolveReply
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import TaskRequest
from tests.unit.cores import COFFEE, NOTE, OPTIONS, World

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


# -- the task layer's quote ----------------------------------------------------------
def test_a_quote_prices_the_task_and_changes_nothing(office):
    w = World(office)
    w.submit(COFFEE)
    w.run(120)  # the coffee is being made: a running subtask, a schedule, solves done
    assert w.task.running is not None and w.task.schedule.entries
    before = copy.deepcopy((w.task.kept, w.task.work))  # the core's whole state
    fleet = Fleet(["r"], find_catalog(), office)
    _, note = fleet.new_task(NOTE, w.now)
    quote = w.task.quote(note, w.now)
    assert isinstance(quote, Quote)
    assert (w.task.kept, w.task.work) == before
    without, with_task = quote.without, quote.with_task
    assert {s.id for s in with_task.subtasks} - {s.id for s in without.subtasks} == {
        s.id for s in note.subtasks
    }
    assert without.state.running is not None and without.state.running == with_task.state.running
    replies = [solve_request(r) for r in (without, with_task)]
    for request, reply in zip((without, with_task), replies, strict=True):
        assert validate_reply(request.subtasks, office, request.state, request.now_s, reply,
                              completed=request.completed) == []  # fmt: skip
    priced = price("r", *replies)
    assert priced.cost == replies[1].objective - replies[0].objective and priced.cost > 0


def test_a_quote_changes_nothing_even_when_the_running_subtask_is_late(office):
    """A solve sent now would expect the late subtask to end later (and count itself):
    a quote computes the same requests and keeps neither."""
    w = World(office)
    w.submit(COFFEE)
    w.run(120)
    running = w.task.running
    assert running is not None
    late = running.expected_end_s + TIMEOUT_GRACE_S + 120
    # the robot still at it, well past its expected end: a timeout waits for its reschedule
    w.task.on_state(msgspec.structs.replace(w.robot.state(w.now), t_s=late), late)
    assert [e.parameter for e in w.task.work.causes] == ["timeout"]
    before = copy.deepcopy((w.task.kept, w.task.work))
    _, note = Fleet(["r"], find_catalog(), office).new_task(NOTE, late)
    quote = w.task.quote(note, late)
    assert isinstance(quote, Quote)
    assert (w.task.kept, w.task.work) == before
    # both solves see the running subtask as a sent one would: ending later than planned
    assert quote.without.state.running == quote.with_task.state.running
    assert quote.without.state.running.expected_end_s > running.expected_end_s


def test_a_quote_of_a_task_the_pool_cannot_take_is_rejected(office):
    w = World(office)
    fleet = Fleet(["r"], find_catalog(), office)
    _, coffee = fleet.new_task(COFFEE, 0)
    w.task.add(coffee, 0)
    again = w.task.quote(coffee, 0)  # the same ids again
    assert isinstance(again, Rejected) and again.errors[0].code == "duplicate_task"
    assert len(w.task.tasks) == 1  # the pool's own copy stays
    fresh = TaskLayer(office, "r", OPTIONS)  # no robot state yet: nothing to price against
    assert isinstance(fresh.quote(coffee, 0), Rejected)


# -- price and rank ---------------------------------------------------------------
def reply(kind: str, objective: int | None) -> SolveReply:
    return SolveReply(solution_type=kind, objective=objective)  # type: ignore[arg-type]


def test_price_is_the_added_objective_or_why_not():
    assert price("r1", reply("optimal", 40), reply("gap_reached", 65)).cost == 25
    full = price("r1", reply("optimal", 40), reply("infeasible", None))
    assert full.cost is None and "no plan with the task" in full.detail and full.without == 40
    stuck = price("r1", reply("time_limit_no_solution", None), reply("optimal", 70))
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
        best = min((q for q in quotes if q.cost is not None), key=lambda q: q.cost)
        assert order[0] == best.robot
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
        assert {p.state for p in w.task.pool(w.now).tasks} == {"done"}, name
        start = RobotState(location=STARTS[name])
        assert validate(w.all_subtasks(), office, start, 0, w.task.executed) == [], name


# -- following a task -------------------------------------------------------------
def placed_on(fleet: Fleet, robot: str, request: TaskRequest = COFFEE, now: int = 0) -> str:
    task_id, task = fleet.new_task(request, now)
    assert not isinstance(task, Faults)
    fleet.assigned(task_id, robot, "t1-x", [], now)
    return task_id


def status(state: str, reason: str = "", task_id: str = "t1-x", t: int = 10) -> TaskStatus:
    return TaskStatus(task_id=task_id, state=state, t_s=t, reason=reason)  # type: ignore[arg-type]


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
    assert move is None and fleet.cancel(over).code == "task_over"
    assert fleet.cancel("f99-GoTo").code == "unknown_task"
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
    assert fleet.rejected(task_id, errors, 100)[0].state == "rejected" and task_id not in fleet.tasks


# -- the deployment file -----------------------------------------------------------
def test_a_fleet_file_gives_each_peer_its_robot(tmp_path):
    from opportune.components.launcher.deployment import DeploymentError, load_deployment, peer_config
    from tests.conftest import ROOT

    d = load_deployment(ROOT / "deploy" / "fleet.toml")
    labels = [p.label for p in d.file.peers]
    assert {"r1/task", "r2/task", "r3/task", "user", "recorder"} <= set(labels) and len(labels) == 14
    fleet = next(p for p in d.file.peers if p.kind == "fleet")
    assert peer_config(d, fleet, hub=1, speed=1).robot == "fleet"  # the file's namespace
    r2 = next(p for p in d.file.peers if p.label == "r2/subtask")
    config = peer_config(d, r2, hub=1, speed=1, robot="renamed")  # --robot renames the fleet's only
    assert config.robot == "r2" and config.name == "subtask" and config.start == "Lab"
    twice = tmp_path / "twice.toml"
    twice.write_text(
        'robot = "f"\nrecord = false\n'
        '[[peers]]\nrobot = "r1"\nname = "task"\nkind = "task"\n'
        '[[peers]]\nname = "task"\nkind = "task"\n'  # the file's own robot: another peer
        '[[peers]]\nrobot = "r1"\nname = "task"\nkind = "task"\nrestart = "on-failure"\n'
    )
    with pytest.raises(DeploymentError) as err:
        load_deployment(twice)
    assert [e.code for e in err.value.errors] == ["duplicate_peer"] and "peers[2]" in err.value.errors[
        0
    ].where
    kept = tmp_path / "kept.toml"
    kept.write_text(
        'record = false\n[[peers]]\nrobot = "r1"\nname = "task"\nkind = "task"\nrestart = "on-failure"\n'
    )
    peer = load_deployment(kept).file.peers[0]
    assert (peer.robot, peer.restart) == ("r1", "on-failure")  # a peer's own settings survive loading


# -- the greedy-insertion baseline -------------------------------------------------
def test_greedy_insertion_prices_a_task_into_the_robots_plan_without_a_solve(office):
    """The plan the robot holds stays in its order; the task goes where it adds
    least; the price is never below the optimum's (a solve may reorder)."""
    from opportune.components.fleet.insertion import insertion_quote
    from opportune.components.scheduler.problem import build_problem
    from opportune.components.scheduler.timing import cost, earliest_times

    w = robot_world(office, "r1")
    fleet = Fleet(["r1"], find_catalog(), office)
    for request in (goto("Lab", end=5400, priority=2), goto("MailRoom", end=5400, priority=5)):
        _, task = fleet.new_task(request, w.now)
        assert isinstance(w.task.add(task, w.now), Accepted)
    w.run(30)  # scheduled: the next quote carries the schedule's order as its hint
    _, note = fleet.new_task(goto("Office101", end=5400, priority=3), w.now)
    quote = w.task.quote(note, w.now)
    assert isinstance(quote, Quote) and quote.without.hint
    greedy = insertion_quote("r1", quote)
    exact = quote_on(w, "r1", note)
    assert greedy.cost is not None and exact.cost is not None and greedy.cost >= exact.cost
    # the same figure by hand: the hint's order timed, then every place for the new subtask tried
    p0, p1 = (build_problem(r.subtasks, r.map, r.state, r.now_s, r.options, r.completed)
              for r in (quote.without, quote.with_task))  # fmt: skip
    kept0 = [next(k for k, s in enumerate(p0.subtasks) if s.id == h) for h in quote.without.hint if
             any(s.id == h for s in p0.subtasks)]  # fmt: skip
    base = cost(p0, kept0, earliest_times(p0, kept0)[1])
    ids = [p0.subtasks[k].id for k in kept0]
    kept1 = [next(k for k, s in enumerate(p1.subtasks) if s.id == i) for i in ids]
    new = next(k for k, s in enumerate(p1.subtasks) if s.id not in ids)
    tries = [kept1[:pos] + [new] + kept1[pos:] for pos in range(len(kept1) + 1)]
    timed = [(order, earliest_times(p1, order)) for order in tries]
    best = min(cost(p1, order, t[1]) for order, t in timed if t is not None)
    assert (greedy.without, greedy.with_task, greedy.cost) == (base, best, best - base)


def test_greedy_insertion_says_why_a_task_does_not_fit(office):
    from opportune.components.fleet.insertion import insertion_quote

    w = robot_world(office, "r1")
    fleet = Fleet(["r1"], find_catalog(), office)
    _, far = fleet.new_task(goto("Lab", end=3600), w.now)
    quote = w.task.quote(far, w.now)
    assert isinstance(quote, Quote)
    # the window shut before the robot could reach the Lab (the quote's own request, narrowed)
    narrow = [msgspec.structs.replace(s, latest_end_s=w.now + 60) if s.id.startswith(far.id) else s
              for s in quote.with_task.subtasks]  # fmt: skip
    tight = msgspec.structs.replace(
        quote, with_task=msgspec.structs.replace(quote.with_task, subtasks=narrow)
    )
    none = insertion_quote("r1", tight)
    assert none.cost is None and "no place for the task" in none.detail and none.without == 0


# -- the bench's stream and figures -------------------------------------------------
def test_the_bench_stream_grows_with_the_fleet_and_keeps_the_three_robot_one():
    from opportune.components.bench.fleet_bench import compared, stream
    from opportune.components.bench.generate import PoolGenerator

    three = stream(36, 1, 180, 3)
    pool = PoolGenerator().pool(36, 1, "office", horizon_min=180)
    assert three == sorted((r for _, r in pool.requests), key=lambda r: r.earliest_start_s)
    ten = stream(120, 1, 180, 10)  # one single-robot day per three robots: three pools of 40 subtasks
    kinds = {"GoTo": 1, "DeliverMessage": 1, "AttendVIP": 1, "Escort": 2, "Transport": 2, "DeliverDrink": 2}
    assert sum(kinds[r.type] for r in ten) == 120
    assert [r.earliest_start_s for r in ten] == sorted(r.earliest_start_s for r in ten)
    paced = [{"policy": "cost", "weighted_end_min": 90.0, "weighted_past_window_start_min": 30.0},
             {"policy": "random", "weighted_end_min": 100.0, "weighted_past_window_start_min": 40.0}]  # fmt: skip
    assert compared(paced) == {"random": {"weighted_end_min": 10.0, "weighted_past_window_start_min": 25.0}}
