"""Monitoring and repair on real peers: each scenario of deploy/scenarios/
played by a world peer, every layer its own process, the clock fast.

Everything is checked from what the peers publish (statuses, decisions,
events) and from the task layer's snapshot (the executed trace, which the
validator must accept), never from a core's internals."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import msgspec
import pytest

from opportune.components.domain.building import find_map
from opportune.components.launcher.client import Client
from opportune.components.launcher.deployment import PeerSpec, load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.runtime.collect import Collector
from opportune.components.verify.validator import validate
from opportune.components.world.scenario import find_scenario
from opportune.schemas import topics
from opportune.schemas.commands import StartSubtask, SubtaskCommand
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Event
from opportune.schemas.pool import Snapshot
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus
from tests.conftest import ROOT, close_and_show, until

LAYERS = ROOT / "tests" / "fixtures" / "layers.toml"
SPEED = 300  # a mission hour in 12 s; the scenarios' margins are a minute or more
# The robot's real times lag its plan by the dispatch latency: the task layer
# commands a subtask on its next 50 ms tick (15 mission seconds at this speed),
# more on a loaded machine. A plan that meets a window's end exactly is executed
# that much late; the executed trace is judged with this allowance.
LATENESS_S = int(SPEED * 0.1)
TERMINAL = {"done", "cancelled", "rejected"}
WATCHED = (topics.STATUS, topics.DECISIONS, topics.EVENTS, topics.STATE, topics.COMMAND)


@dataclass
class Run:
    statuses: list[TaskStatus] = field(default_factory=list)
    decisions: list[Decision] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    states: list[RobotState] = field(default_factory=list)
    commands: list[SubtaskCommand] = field(default_factory=list)
    snapshot: Snapshot | None = None

    def last(self, task_id: str) -> TaskStatus:
        return [s for s in self.statuses if s.task_id == task_id][-1]

    def executed(self) -> list[str]:
        assert self.snapshot is not None
        return [e.subtask_id for e in self.snapshot.pool.executed]

    def steps(self) -> set[tuple[str, str]]:
        return {(d.action, d.step) for d in self.decisions}


def play(name: str, robot: str, policy: str = "slides", speed: float = SPEED) -> Run:
    """Launch the layers (the task layer with repair ``policy``) and a world peer
    playing ``name`` at ``speed``; return once every submitted task is over, with what
    was published."""
    base = load_deployment(LAYERS)
    world = PeerSpec(name="world", kind="world", config={"scenario": name})
    peers = [
        msgspec.structs.replace(p, config={**p.config, "policy": policy}) if p.kind == "task" else p
        for p in base.file.peers
    ]
    deployment = msgspec.structs.replace(base, file=msgspec.structs.replace(base.file, peers=[*peers, world]))
    expected = find_scenario(name).requests
    run = Run()
    launch = Launch(deployment, robot=robot, port=0, echo=None, speed=speed)
    try:
        launch.start()
        assert launch.session is not None
        with Collector(launch.session, launch.keys, WATCHED, keep=True) as heard:

            def last() -> dict[str, str]:
                return {s.task_id: s.state for s in heard.messages(topics.STATUS)}

            def ended() -> bool:
                states = last()
                return len(states) >= expected and all(s in TERMINAL for s in states.values())

            until(f"{name} to end", ended, 60, failed=launch.check, seen=last)
            with Client(robot, [launch.endpoint]) as client:
                run.snapshot = client.snapshot()
        run.statuses, run.decisions = heard.messages(topics.STATUS), heard.messages(topics.DECISIONS)
        run.events, run.states = heard.messages(topics.EVENTS), heard.messages(topics.STATE)
        run.commands = heard.messages(topics.COMMAND)
    finally:
        close_and_show(launch)
    return run


@pytest.fixture
def scenario(request: pytest.FixtureRequest):
    robot = re.sub(r"[^A-Za-z0-9_-]", "-", request.node.name)[:48]
    return lambda name, policy="slides": play(name, robot, policy)


def assert_valid_trace(run: Run) -> None:
    """The validator accepts every executed subtask, with its real times.

    The trace is cut where the robot was interrupted: it stopped wherever it
    was (the robot's state says where), and the next segment starts there,
    with what was done before it as completed subtasks (a dependent's
    cool-down counts from their real ends)."""
    assert run.snapshot is not None
    executed = run.snapshot.pool.executed
    # Every subtask the robot was told to run; the very first command may
    # precede this test's subscriber, so the pool's subtasks fill in, and a
    # first run redone since (``x`` became ``x.redo1``) is that one, renamed back.
    subtasks = {s.id: s for p in run.snapshot.pool.tasks for s in p.task.subtasks}
    subtasks |= {c.subtask.id: c.subtask for c in run.commands if isinstance(c, StartSubtask)}
    for e in executed:
        if e.subtask_id not in subtasks and f"{e.subtask_id}.redo1" in subtasks:
            subtasks[e.subtask_id] = msgspec.structs.replace(
                subtasks[f"{e.subtask_id}.redo1"], id=e.subtask_id
            )
    stops = [
        (s.finished.t_s, s.location) for s in run.states if s.finished and s.finished.outcome == "interrupted"
    ]
    stops = sorted(set(stops))
    cuts = [(0, "Home"), *stops]
    completed: dict[str, int] = {}
    for k, (t, where) in enumerate(cuts):
        until = cuts[k + 1][0] if k + 1 < len(cuts) else None
        segment = [e for e in executed if e.start_s >= t and (until is None or e.start_s < until)]
        if segment:
            ran = [_allowing_lateness(subtasks[e.subtask_id]) for e in segment]
            before = [_allowing_lateness(subtasks[i]) for i in completed]
            errors = validate([*before, *ran], find_map("office"), RobotState(location=where), segment[0].start_s,
                              segment, completed=completed)  # fmt: skip
            assert errors == [], errors
        completed.update({e.subtask_id: e.end_s for e in segment})
    assert len(completed) == len(executed)


def _allowing_lateness(sub):  # noqa: ANN001, ANN202
    """``sub`` with its latest end (a soft window's hard end: how late it ends is the
    entry's to say) and cool-down later by the dispatch latency (LATENESS_S)."""
    cooldown = sub.cooldown_s + LATENESS_S if sub.cooldown_s is not None else None
    if sub.late_cost_per_min is not None:
        hard = sub.latest_end_hard_s + LATENESS_S if sub.latest_end_hard_s is not None else None
        return msgspec.structs.replace(sub, latest_end_hard_s=hard, cooldown_s=cooldown)
    return msgspec.structs.replace(sub, latest_end_s=sub.latest_end_s + LATENESS_S, cooldown_s=cooldown)


def test_1_vip_first_then_resume_b(scenario):
    run = scenario("coffee_vip_first")
    assert ("interrupt", "opportunity_redo_subtask") in run.steps()
    assert run.executed() == ["t1-DeliverThermos.make", "t2-AttendVIP.greet", "t1-DeliverThermos.deliver"]
    assert run.last("t1-DeliverThermos").state == "done" and run.last("t2-AttendVIP").state == "done"
    assert any(
        "interrupted and redone later" in s.reason for s in run.statuses if s.task_id == "t1-DeliverThermos"
    )
    assert_valid_trace(run)


def test_2_redo_a_and_b(scenario):
    run = scenario("coffee_redo")
    assert ("redo", "opportunity_redo_task") in run.steps()
    assert run.executed() == ["t1-DeliverDrink.make", "t2-AttendVIP.greet", "t1-DeliverDrink.make.redo1",
                              "t1-DeliverDrink.deliver.redo1"]  # fmt: skip
    assert run.last("t1-DeliverDrink").state == "done" and "redone" in run.last("t1-DeliverDrink").reason
    assert_valid_trace(run)


def test_3_vip_after_b(scenario):
    run = scenario("coffee_vip_after")
    assert {step for _, step in run.steps()} == {""}  # rescheduled, nothing repaired
    assert run.executed() == ["t1-DeliverDrink.make", "t1-DeliverDrink.deliver", "t2-AttendVIP.greet"]
    assert any(e.parameter == "vip" and e.scope == "domain" for e in run.events)
    assert_valid_trace(run)


def test_4_cancel_a_and_b(scenario):
    run = scenario("coffee_cancel_coffee")
    cancel = next(d for d in run.decisions if d.action == "cancel")
    assert cancel.step == "opportunity_cancel_current" and cancel.task_id == "t1-DeliverDrink"
    assert cancel.gains == {"cancel t1-DeliverDrink": 10, "cancel t2-AttendVIP": 5}
    coffee = run.last("t1-DeliverDrink")
    assert coffee.state == "cancelled" and "g = 10" in coffee.reason
    assert run.last("t2-AttendVIP").state == "done"
    assert_valid_trace(run)


def test_5_cancel_the_vip(scenario):
    run = scenario("coffee_cancel_vip")
    reject = next(d for d in run.decisions if d.action == "reject")
    assert reject.step == "opportunity_cancel_new" and reject.task_id == "t2-AttendVIP"
    assert reject.gains == {"cancel t1-DeliverDrink": 10, "cancel t2-AttendVIP": 20}
    assert run.last("t2-AttendVIP").state == "cancelled" and "larger gain" in run.last("t2-AttendVIP").reason
    assert run.last("t1-DeliverDrink").state == "done"
    assert_valid_trace(run)


def test_6_a_quick_vip_fitted_in_before_the_coffee_cools(scenario):
    run = scenario("coffee_quick_vip")
    assert ("interrupt", "opportunity_redo_subtask") in run.steps()
    assert run.executed() == ["t1-DeliverThermos.make", "t2-QuickVIP.greet", "t1-DeliverThermos.deliver"]
    assert_valid_trace(run)


def test_a_blocked_path_forces_a_new_route_and_order(scenario):
    run = scenario("blocked_path")
    assert any(e.parameter == "blocked_path" for e in run.events)
    assert run.executed() == ["t1-GoTo.visit", "t3-DeliverMessage.tell", "t2-GoTo.visit"]
    assert "Elevator1-Elevator2 blocked" in run.last("t2-GoTo").reason or any(
        "blocked" in d.reason for d in run.decisions
    )
    assert_valid_trace(run)


def test_a_timeout_cancels_the_lowest_priority_task(scenario):
    run = scenario("timeout")
    assert any(e.parameter == "timeout" for e in run.events)
    cancel = next(d for d in run.decisions if d.action == "cancel")
    assert cancel.step == "failure_cancel_next" and "timeout" in cancel.invariants
    assert run.last("t1-GoTo").state == "cancelled" and "lowest priority" in run.last("t1-GoTo").reason
    assert run.last("t2-DeliverMessage").state == "done"
    assert_valid_trace(run)


def test_a_stolen_coffee_is_made_again(scenario):
    run = scenario("stolen_coffee")
    lost = [e for e in run.events if e.parameter == "object:HotCoffee"]
    assert len(lost) == 1 and lost[0].scope == "specific" and lost[0].task_id == "t1-DeliverDrink"
    assert ("redo", "specific_repair") in run.steps()
    assert run.executed()[-2:] == ["t1-DeliverDrink.make.redo1", "t1-DeliverDrink.deliver.redo1"]
    assert run.last("t1-DeliverDrink").state == "done"
    assert_valid_trace(run)


def test_the_person_met_on_the_way_gets_the_coffee_early(scenario):
    run = scenario("met_on_the_way")
    assert ("relocate", "specific_repair") in run.steps()
    assert run.snapshot is not None
    last = run.snapshot.pool.executed[-1]
    assert last.end_location == "Kitchen" and last.end_s < 780
    assert "Alice seen at Kitchen" in run.last("t1-DeliverDrink").reason
    assert_valid_trace(run)


def test_a_user_cancels_the_running_task(scenario):
    run = scenario("user_cancel")
    mine = [d.action for d in run.decisions if d.task_id == "t1-DeliverDrink"]
    assert mine[:2] == ["interrupt", "cancel"]
    coffee = run.last("t1-DeliverDrink")
    assert coffee.state == "cancelled" and coffee.reason == "Alice went to a meeting"
    assert run.last("t2-DeliverMessage").state == "done"
    assert_valid_trace(run)


def test_a_parcel_is_done_late_rather_than_cancelled(scenario):
    run = scenario("parcel_late", policy="weighed")
    late = [d for d in run.decisions if d.step == "done_late" and d.task_id == "t1-DeliverParcel"]
    assert len(late) == 1 and "min late rather than cancelled" in late[0].reason, run.decisions
    assert "cancel t1-DeliverParcel: loses" in late[0].reason  # what hard windows would have done, weighed
    assert not any(d.action in ("cancel", "reject") for d in run.decisions)
    told = [s for s in run.statuses if s.task_id == "t1-DeliverParcel" and s.expected_late_s]
    assert told and all(re.search(r"expected \d+ min late$", s.reason) for s in told)
    assert run.last("t1-DeliverParcel").state == "done" and run.last("t2-AttendVIP").state == "done"
    assert run.executed() == ["t1-DeliverParcel.pick", "t2-AttendVIP.greet", "t1-DeliverParcel.drop"]
    assert run.snapshot is not None and run.snapshot.pool.executed[-1].late_s > 0
    assert_valid_trace(run)
