"""Every monitoring-and-repair scenario of deploy/scenarios/ played through
the pure cores (no Zenoh): the decisions and the outcome each is set up for.
tests/integration/test_repair.py plays the same files on real peers."""

from __future__ import annotations

import pytest

from opportune.components.domain.building import find_map
from opportune.components.verify.validator import validate
from opportune.schemas.state import RobotState
from tests.unit.cores import Played, orders, play


def steps(p: Played) -> list[tuple[str, str]]:
    return [(d.action, d.step) for d in p.decisions]


def valid_trace(p: Played) -> None:
    assert p.task is not None
    executed = p.task.executed
    if not executed:
        return
    subtasks = {s.id: s for h in p.task.tasks.values() for s in h.task.subtasks}
    done = {e.subtask_id for e in executed}
    # a redone task keeps its first run in the trace: check each run against the subtask it was
    ran = [s for s in subtasks.values() if s.id in done]
    errors = validate(ran, find_map("office"), RobotState(location="Home"), executed[0].start_s, executed)
    assert [e for e in errors if "cool" in e.detail or "window" in e.detail or "overlap" in e.detail] == []


def test_1_vip_first_then_resume_b():
    p = play("coffee_vip_first")
    assert ("interrupt", "opportunity_redo_subtask") in steps(p)
    assert p.last("coffee").state == "done" and p.last("vip").state == "done"
    order = [e.subtask_id for e in p.task.executed]
    assert order == ["t1-DeliverThermos.make", "t2-AttendVIP.greet", "t1-DeliverThermos.deliver"]
    valid_trace(p)


def test_2_redo_a_and_b():
    p = play("coffee_redo")
    assert ("redo", "opportunity_redo_task") in steps(p)
    order = [e.subtask_id for e in p.task.executed]
    assert order == ["t1-DeliverDrink.make", "t2-AttendVIP.greet", "t1-DeliverDrink.make.redo1",
                     "t1-DeliverDrink.deliver.redo1"]  # fmt: skip
    assert p.last("coffee").state == "done" and "redone" in p.last("coffee").reason


def test_3_vip_after_b():
    p = play("coffee_vip_after")
    assert all(step == "" for _, step in steps(p))  # a plain reschedule, no repair
    assert [e.subtask_id for e in p.task.executed][-1] == "t2-AttendVIP.greet"


def test_4_cancel_a_and_b():
    p = play("coffee_cancel_coffee")
    cancel = next(d for d in p.decisions if d.action == "cancel")
    assert cancel.step == "opportunity_cancel_current" and cancel.task_id == "t1-DeliverDrink"
    assert cancel.gains == {"cancel t1-DeliverDrink": 10, "cancel t2-AttendVIP": 5}
    assert p.last("coffee").state == "cancelled" and "larger gain" in p.last("coffee").reason
    assert p.last("vip").state == "done"


def test_5_cancel_the_vip():
    p = play("coffee_cancel_vip")
    reject = next(d for d in p.decisions if d.action == "reject")
    assert reject.step == "opportunity_cancel_new" and reject.task_id == "t2-AttendVIP"
    assert reject.gains == {"cancel t1-DeliverDrink": 10, "cancel t2-AttendVIP": 20}
    assert p.last("vip").state == "cancelled" and p.last("coffee").state == "done"


def test_6_a_quick_vip_fitted_in_before_the_coffee_cools():
    p = play("coffee_quick_vip")
    assert ("interrupt", "opportunity_redo_subtask") in steps(p)
    order = [e.subtask_id for e in p.task.executed]
    assert order == ["t1-DeliverThermos.make", "t2-QuickVIP.greet", "t1-DeliverThermos.deliver"]
    valid_trace(p)


def test_a_blocked_path_forces_a_new_order():
    p = play("blocked_path")
    assert any(e.parameter == "blocked_path" for e in p.events)
    assert orders(p)[0][1:] == ["t2-GoTo.visit", "t3-DeliverMessage.tell"]
    assert orders(p)[-1][-2:] == ["t3-DeliverMessage.tell", "t2-GoTo.visit"]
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
    assert [e.subtask_id for e in p.task.executed][-2:] == ["t1-DeliverDrink.make.redo1",
                                                            "t1-DeliverDrink.deliver.redo1"]  # fmt: skip
    assert p.last("coffee").state == "done"


def test_the_target_person_met_on_the_way_gets_the_coffee_early():
    p = play("met_on_the_way")
    assert ("relocate", "specific_repair") in steps(p)
    last = p.task.executed[-1]
    assert last.end_location == "Kitchen" and last.end_s < 780  # before it would have reached Office101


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
