"""The task layer's repair (components/task/repair.py), through the pure cores (no Zenoh).

- every monitoring-and-repair scenario of deploy/scenarios/ played through the
  cores: the decisions, the reasons people are told and the outcome each is set
  up for (tests/integration/test_repair.py plays a few of them on real peers,
  for what only processes show: the world's changes crossing the wire, the
  robot's real latency, the trace the validator judges with real times);
- the repair wiring driven directly: events that arrive together cause one
  reschedule, and its decision names them all;
- a task the robot cannot reach in time is cancelled with a reason a person can
  read (seconds of travel and work, mission times, never the solver's units);
- plans that must still hold a second later (issue 19, "the coffee that fits").

Every schedule solved here goes through the independent validator."""

from __future__ import annotations

import re
from typing import TypeGuard

import pytest

from opportune.components.bench.play import measure
from opportune.components.bench.play import play as play_mission
from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler.solve import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.user.core import Faults, UserLayer
from opportune.components.verify.validator import validate
from opportune.components.world.scenario import Submission, load_scenario
from opportune.schemas.solve import Scheduled, SolveOptions, SolveReply
from opportune.schemas.state import Path, RobotState
from opportune.schemas.task import Task, TaskRequest
from tests.conftest import ROOT
from tests.unit.cores import Played, executed, orders, play

FIXTURES = ROOT / "tests" / "fixtures"


def feasible(reply: SolveReply) -> TypeGuard[Scheduled]:
    return isinstance(reply, Scheduled)


OFFICE = find_map("office")


def task(task_id: str, request: TaskRequest) -> Task:
    return Task(id=task_id, request=request, subtasks=find_catalog().decompose(request, task_id, OFFICE))


def settled(layer: TaskLayer, now: int) -> list:
    """Step, answering every solve at once; the solve requests sent."""
    asked = []
    out = layer.step(now)
    while out.solve is not None:
        asked.append(out.solve)
        layer.on_solve_reply(solve_request(out.solve), now)
        out = layer.step(now)
    return asked


def steps(p: Played) -> list[tuple[str, str]]:
    return [(d.action, d.step) for d in p.decisions]


def valid_trace(p: Played) -> None:
    assert p.task is not None
    trace = executed(p)
    if not trace:
        return
    subtasks = {s.id: s for h in p.task.pool.kept.tasks.values() for s in h.task.subtasks}
    done = {e.subtask_id for e in trace}
    # a redone task keeps its first run in the trace: check each run against the subtask it was
    ran = [s for s in subtasks.values() if s.id in done]
    errors = validate(ran, find_map("office"), RobotState(location="Home"), trace[0].start_s, trace)
    assert [e for e in errors if "cool" in e.detail or "window" in e.detail or "overlap" in e.detail] == []


# The six hot-coffee outcomes under the weighed policy (docs/policies.md gives them
# beside the slides'): the same outcome each time, each decision saying what it weighed.
WEIGHED_SIX = {
    "coffee_vip_first": ("done", "done", "opportunity_redo_subtask"),
    "coffee_redo": ("done", "done", "opportunity_redo_task"),
    "coffee_vip_after": ("done", "done", ""),
    "coffee_cancel_coffee": ("cancelled", "done", "opportunity_cancel_current"),
    "coffee_cancel_vip": ("done", "cancelled", "opportunity_cancel_new"),
    "coffee_quick_vip": ("done", "done", "opportunity_redo_subtask"),
}


def test_a_goto_too_far_for_its_window_is_cancelled_saying_the_travel_and_the_times():
    office = find_map("office")
    user, task = UserLayer(find_catalog(), office), TaskLayer(office, "r", SolveOptions(time_limit_s=2))
    now = 639
    task.on_state(SimRobot(office, "r", "Home").state(now), now)
    # a minute to get from Home to the Lab, which is further than that
    _, made = user.new_task(TaskRequest(type="GoTo", owner="Ann", earliest_start_s=now, latest_end_s=now + 60,
                                        params={"room": "Lab"}), now)  # fmt: skip
    assert not isinstance(made, Faults)
    task.add(made, now)
    for k in range(5):
        out = task.step(now + k)
        if out.solve is not None:
            task.on_solve_reply(solve_request(out.solve), now + k)
    held = task.pool.kept.tasks[made.id]
    assert held.state == "cancelled"
    reason = held.reason
    assert "cannot end by its latest end, mission 11:39" in reason, reason
    assert re.search(r"the least travel to it \(\d+ s\) and its work there \(\d+ s\) end at mission \d+:\d\d", reason)
    assert "lowest priority" in reason  # the failure policy's own words follow


# -- plans that break a second later -------------------------------------------------
def test_a_coffee_the_policy_gave_a_task_up_for_is_still_planned_a_second_later():
    # Bob's drink takes exactly its cool-down; a GoTo in the Lab cannot fit
    # beside it.  The policy cancels the GoTo for the coffee; the next solves,
    # with make running, must find the coffee's plan still feasible.
    p = play_mission(load_scenario(FIXTURES / "coffee_gave_up_for.toml"))
    cancels = [d for d in p.decisions if d.action in ("cancel", "reject")]
    assert [d.task_id for d in cancels] == [p.names["lab"]]
    after = [s for s in p.solves if s.t_s > cancels[0].t_s]
    assert after and all(feasible(s.reply) for s in after)
    assert p.last("coffee").state == "done"
    assert measure(p).cancelled_soon == 0 and measure(p).broken == 0


def test_an_interruption_then_runs_the_plan_it_was_made_with():
    # A thermos of coffee is under way; a message for Bob arrives whose window
    # holds it only if the robot goes now.  The policy interrupts the coffee;
    # the message must then start at once (the plan said so), so it ends by its
    # latest end, and every solve after it finds the plan still feasible.
    p = play_mission(load_scenario(FIXTURES / "message_needs_now.toml"))
    assert any(d.action == "interrupt" and d.step == "opportunity_redo_subtask" for d in p.decisions)
    message = p.names["message"]
    (run,) = [r for r in p.runs if r.task_id == message]
    request = next(e.request for e in load_scenario(FIXTURES / "message_needs_now.toml").events
                   if isinstance(e, Submission) and e.name == "message")  # fmt: skip
    assert run.end_s is not None, "the message never ended"
    assert run.start_s == request.earliest_start_s and run.end_s <= request.latest_end_s
    assert p.last("message").state == "done" and p.last("coffee").state == "done"
    assert measure(p).broken == 0


def test_events_of_one_tick_are_one_reschedule_naming_every_cause():
    layer = TaskLayer(OFFICE, "r", SolveOptions(time_limit_s=2.0))
    layer.on_state(RobotState(location="Home", t_s=0), 0)
    later = TaskRequest(
        type="GoTo", owner="Grace", earliest_start_s=3000, latest_end_s=9000, params={"room": "Lab"}
    )
    note = TaskRequest(type="DeliverMessage", owner="Carol", earliest_start_s=3000, latest_end_s=9000,
                       params={"person": "Bob"})  # fmt: skip
    layer.add(task("a", later), 0)
    layer.add(task("b", note), 0)
    assert len(settled(layer, 0)) == 1
    # two states before the next tick: a VIP, a blocked path, Bob seen elsewhere
    layer.on_state(RobotState(location="Home", t_s=10, vip_present=True), 10)
    layer.on_state(
        RobotState(
            location="Home", t_s=11, vip_present=True, blocked_paths=[Path(a="Elevator1", b="Elevator2")]
        ),
        11,
    )
    asked = settled(layer, 11)
    assert len(asked) == 1  # one reschedule for all of them
    # the previous order goes with it, a start for the new one
    assert sorted(asked[0].hint) == ["a.visit", "b.tell"]


def test_the_reschedule_decision_names_the_events_and_invariants():
    layer = TaskLayer(OFFICE, "r", SolveOptions(time_limit_s=2.0))
    layer.on_state(RobotState(location="Home", t_s=0), 0)
    later = TaskRequest(
        type="GoTo", owner="Grace", earliest_start_s=3000, latest_end_s=9000, params={"room": "Lab"}
    )
    layer.add(task("a", later), 0)
    settled(layer, 0)
    layer.on_state(RobotState(location="Home", t_s=10, vip_present=True), 10)
    layer.on_state(
        RobotState(
            location="Home", t_s=11, vip_present=True, blocked_paths=[Path(a="Elevator1", b="Elevator2")]
        ),
        11,
    )
    out = layer.step(11)
    assert out.solve is not None and [type(e).__name__ for e in out.events] == ["Opportunity", "Failure"]
    layer.on_solve_reply(solve_request(out.solve), 11)
    out = layer.step(11)
    (decision,) = out.decisions
    assert decision.action == "reschedule" and decision.invariants == ["vip", "blocked_path"]
    assert decision.request_id == "r-solve-2" and "Elevator1-Elevator2 blocked" in decision.reason
    assert out.solve is None


def test_a_repair_cancels_a_minimal_set_each_task_with_its_own_reason():
    # Bob's coffee (9) holds only if the robot starts now; a GoTo to the Lab
    # (7) and one to Office203 (6) fit together, but not beside the coffee;
    # two GoTos nearby (2, 4) fit beside anything.  Cancelling the lowest
    # priority first finds a plan only once 2, 4, 6 and 7 are out; putting
    # each back, the highest first, keeps 2 and 4.
    layer = TaskLayer(OFFICE, "r", SolveOptions(time_limit_s=2.0))
    layer.on_state(RobotState(location="Home", t_s=0), 0)

    def goto(room: str, end: int, priority: int) -> TaskRequest:
        return TaskRequest(type="GoTo", owner="x", latest_end_s=end, priority=priority, params={"room": room})

    layer.add(task("coffee", TaskRequest(type="DeliverDrink", owner="Bob", latest_end_s=840, priority=9,
                                         params={"person": "Bob"})), 0)  # fmt: skip
    layer.add(task("lab", goto("Lab", 600, 7)), 0)
    layer.add(task("o203", goto("Office203", 600, 6)), 0)
    layer.add(task("kitchen", goto("Kitchen", 5000, 4)), 0)
    layer.add(task("home", goto("Home", 5000, 2)), 0)
    out = layer.step(0)
    decisions = []
    while out.solve is not None:
        layer.on_solve_reply(solve_request(out.solve), 0)
        decisions += out.decisions
        out = layer.step(0)
    decisions += out.decisions
    cancelled = {d.task_id: d for d in decisions if d.action in ("cancel", "reject")}
    assert set(cancelled) == {"lab", "o203"}
    assert {t for t, h in layer.pool.kept.tasks.items() if h.state in ("scheduled", "running")} == {"coffee", "kitchen", "home"}
    lab, o203 = layer.pool.kept.tasks["lab"].reason, layer.pool.kept.tasks["o203"].reason
    assert "lab is cancelled: lowest priority (7); putting it back left no plan" in lab
    assert "o203 is cancelled: lowest priority (6); putting it back left no plan" in o203
    (resched,) = [d for d in decisions if d.action == "reschedule"]
    assert resched.tried == [
        "cancel home: no plan",
        "cancel home, kitchen: no plan",
        "cancel home, kitchen, o203: no plan",
        "cancel home, kitchen, o203, lab: a plan",
        "put back lab, cancel home, kitchen, o203: no plan",
        "put back o203, cancel home, kitchen, lab: no plan",
        "put back kitchen, cancel home, o203, lab: a plan",
        "put back home, cancel o203, lab: a plan",
    ]
    assert cancelled["lab"].tried == resched.tried and "home, kitchen put back" in resched.reason


def test_1_vip_first_then_resume_b():
    p = play("coffee_vip_first")
    assert ("interrupt", "opportunity_redo_subtask") in steps(p)
    assert p.last("coffee").state == "done" and p.last("vip").state == "done"
    order = [e.subtask_id for e in executed(p)]
    assert order == ["t1-DeliverThermos.make", "t2-AttendVIP.greet", "t1-DeliverThermos.deliver"]
    assert any("interrupted and redone later" in s.reason for s in p.statuses if s.task_id == "t1-DeliverThermos")
    valid_trace(p)


def test_2_redo_a_and_b():
    p = play("coffee_redo")
    assert ("redo", "opportunity_redo_task") in steps(p)
    order = [e.subtask_id for e in executed(p)]
    assert order == ["t1-DeliverDrink.make", "t2-AttendVIP.greet", "t1-DeliverDrink.make.redo1",
                     "t1-DeliverDrink.deliver.redo1"]  # fmt: skip
    assert p.last("coffee").state == "done" and "redone" in p.last("coffee").reason


def test_3_vip_after_b():
    p = play("coffee_vip_after")
    assert all(step == "" for _, step in steps(p))  # a plain reschedule, no repair
    order = [e.subtask_id for e in executed(p)]
    assert order == ["t1-DeliverDrink.make", "t1-DeliverDrink.deliver", "t2-AttendVIP.greet"]
    assert any(e.parameter == "vip" and e.scope == "domain" for e in p.events)
    valid_trace(p)


def test_4_cancel_a_and_b():
    p = play("coffee_cancel_coffee")
    cancel = next(d for d in p.decisions if d.action == "cancel")
    assert cancel.step == "opportunity_cancel_current" and cancel.task_id == "t1-DeliverDrink"
    assert cancel.gains == {"cancel t1-DeliverDrink": 10, "cancel t2-AttendVIP": 5}
    coffee = p.last("coffee")
    assert coffee.state == "cancelled" and "larger gain" in coffee.reason and "g = 10" in coffee.reason
    assert p.last("vip").state == "done"


def test_5_cancel_the_vip():
    p = play("coffee_cancel_vip")
    reject = next(d for d in p.decisions if d.action == "reject")
    assert reject.step == "opportunity_cancel_new" and reject.task_id == "t2-AttendVIP"
    assert reject.gains == {"cancel t1-DeliverDrink": 10, "cancel t2-AttendVIP": 20}
    assert p.last("vip").state == "cancelled" and "larger gain" in p.last("vip").reason
    assert p.last("coffee").state == "done"


def test_6_a_quick_vip_fitted_in_before_the_coffee_cools():
    p = play("coffee_quick_vip")
    assert ("interrupt", "opportunity_redo_subtask") in steps(p)
    order = [e.subtask_id for e in executed(p)]
    assert order == ["t1-DeliverThermos.make", "t2-QuickVIP.greet", "t1-DeliverThermos.deliver"]
    valid_trace(p)


def test_a_blocked_path_forces_a_new_order():
    p = play("blocked_path")
    assert any(e.parameter == "blocked_path" for e in p.events)
    assert orders(p)[0][1:] == ["t2-GoTo.visit", "t3-DeliverMessage.tell"]
    assert orders(p)[-1][-2:] == ["t3-DeliverMessage.tell", "t2-GoTo.visit"]
    assert [e.subtask_id for e in executed(p)] == ["t1-GoTo.visit", "t3-DeliverMessage.tell", "t2-GoTo.visit"]
    assert "Elevator1-Elevator2 blocked" in p.last("lab").reason or any("blocked" in d.reason for d in p.decisions)
    assert all(p.last(n).state == "done" for n in ("kitchen", "lab", "message"))


def test_a_timeout_cancels_the_lowest_priority_task():
    p = play("timeout")
    assert any(e.parameter == "timeout" for e in p.events)
    cancel = next(d for d in p.decisions if d.action == "cancel")
    assert cancel.step == "failure_cancel_next" and "timeout" in cancel.invariants
    assert p.last("lab").state == "cancelled" and "lowest priority" in p.last("lab").reason
    assert p.last("message").state == "done"


def test_a_stolen_coffee_is_made_again():
    p = play("stolen_coffee")
    (event,) = [e for e in p.events if e.parameter == "object:HotCoffee"]
    assert event.scope == "specific" and event.task_id == "t1-DeliverDrink"
    assert ("redo", "specific_repair") in steps(p)
    assert [e.subtask_id for e in executed(p)][-2:] == ["t1-DeliverDrink.make.redo1",
                                                            "t1-DeliverDrink.deliver.redo1"]  # fmt: skip
    assert p.last("coffee").state == "done"


def test_the_target_person_met_on_the_way_gets_the_coffee_early():
    p = play("met_on_the_way")
    assert ("relocate", "specific_repair") in steps(p)
    last = executed(p)[-1]
    assert last.end_location == "Kitchen" and last.end_s < 780  # before it would have reached Office101
    assert "Alice seen at Kitchen" in p.last("coffee").reason


@pytest.mark.parametrize("scenario", ["user_cancel"])
def test_a_user_cancels_the_running_task(scenario):
    p = play(scenario)
    assert [d.action for d in p.decisions if d.task_id == "t1-DeliverDrink"][:2] == ["interrupt", "cancel"]
    assert p.last("coffee").state == "cancelled" and p.last("coffee").reason == "Alice went to a meeting"
    assert p.last("message").state == "done"


def test_the_demo_morning_keeps_every_task_it_can():
    p = play("demo")
    assert p.last("coffee").state == "done" and p.last("vip").state == "done"
    assert p.last("printer").state == "cancelled" and "printout" in p.last("printer").reason
    assert all(p.last(n).state == "done" for n in ("message", "mail", "visitor"))


@pytest.mark.parametrize("scenario", sorted(WEIGHED_SIX))
def test_the_six_coffee_outcomes_under_the_weighed_policy(scenario):
    from opportune.components.bench.play import play as play_mission
    from opportune.components.world.scenario import find_scenario
    from opportune.schemas.solve import SolveOptions

    coffee, vip, step = WEIGHED_SIX[scenario]
    p = play_mission(find_scenario(scenario), SolveOptions(time_limit_s=2.0, gap=0.05), policy="weighed")
    assert (p.last("coffee").state, p.last("vip").state) == (coffee, vip)
    steps = {d.step for d in p.decisions if d.action == "reschedule"}
    assert steps <= {step, ""}
    if step:
        (chosen,) = [d for d in p.decisions if d.action == "reschedule" and d.step == step]
        assert "weighed:" in chosen.reason
