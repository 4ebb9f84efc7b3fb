"""The weighed repair policy (components/task/weighed.py, issue 18): scripted outcomes for its steps; a task done
late when that loses less than cancelling it, the decision saying what it weighed."""

from __future__ import annotations

from opportune.components.bench.play import Played, measure, play
from opportune.components.domain.building import find_map
from opportune.components.launcher.deployment import find_deployment
from opportune.components.task.policy import TaskView
from opportune.components.task.weighed import Situation, WeighedRepair
from opportune.components.verify.validator import validate, validate_reply
from opportune.components.world.scenario import Event, Scenario, Submission, find_scenario
from opportune.schemas.solve import SolveOptions, entries_of
from opportune.schemas.state import RobotState
from opportune.schemas.task import TaskRequest
from tests.unit.cores import executed, task_layer

OPTIONS = SolveOptions(time_limit_s=2.0, gap=0.05)


OFFICE = find_map("office")


PARCEL, VIP = "t1-DeliverParcel", "t2-AttendVIP"


def parcel_late(policy: str) -> Played:
    return play(find_scenario("parcel_late"), OPTIONS, policy=policy, horizon_s=5000)


def every_plan_valid(p: Played) -> None:
    """Every schedule the scheduler returned, the hard-window trials' too, passes the validator."""
    for s in p.solves:
        if entries_of(s.reply):
            r = s.request
            errors = validate_reply(r.subtasks, OFFICE, r.state, r.now_s, s.reply, completed=r.completed)
            assert errors == [], (s.reply.request_id, errors)


def hard_solves(p: Played) -> int:
    """Solves of the repair's hard-window trials (a soft subtask asked with its window hard)."""
    return sum(1 for s in p.solves if any(x.type in ("PickUp", "DropOff") and x.late_cost_per_min is None
                                          for x in s.request.subtasks if x.task_id.endswith("DeliverParcel")))  # fmt: skip


def _parcel_and_goto(allowed_late_s: int) -> Played:
    """A parcel picked up upstairs (by 18:00), then at 1:00 a GoTo to the lab by 11:40
    (priority 1): both fit only with the parcel 2 minutes late."""
    events: list[Event] = [
        Submission(at_s=0, name="parcel", request=TaskRequest(
            type="DeliverParcel", owner="Bob", latest_end_s=1080, latest_end_hard_s=1080 + allowed_late_s,
            params={"object": "Parcel", "from": "PrinterRoom", "to": "MailRoom"})),
        Submission(at_s=60, name="goto", request=TaskRequest(
            type="GoTo", owner="Carol", earliest_start_s=60, latest_end_s=700, params={"room": "Lab"})),
    ]  # fmt: skip
    return play(Scenario(source="parcel and goto", description="", events=events), OPTIONS, policy="weighed",
                horizon_s=5000)  # fmt: skip


def view(task_id: str, priority: int, start: int = 0, end: int = 3600) -> TaskView:
    return TaskView(task_id=task_id, priority=priority, earliest_start_s=start, latest_end_s=end)


def run(repair: WeighedRepair, feasible) -> list[str]:
    labels = []
    while (trial := repair.next()) is not None:
        labels.append(trial.label())
        repair.outcome(trial, feasible(trial), frozenset({"coffee", "goto", "vip", "mail", "note"}))
    return labels


COFFEE, GOTO = view("coffee", 10), view("goto", 1)


HALF_MADE = Situation(spent_s=240, whole_s=660)  # 240 s into the make step of a 660 s coffee


# -- the case of issue 18, on deploy/office.toml ---------------------------------------------
def office_options() -> SolveOptions:
    (task,) = [p for p in find_deployment("office").file.peers if p.kind == "task"]
    return SolveOptions(**task.config["options"])


GOTO_WHILE_MAKING = Scenario(source="issue 18", description="a priority-1 GoTo while a coffee is made", events=[
    Submission(at_s=0, name="coffee", request=TaskRequest(type="DeliverDrink", owner="Alice", latest_end_s=1200,
                                                          priority=10, params={"person": "Alice"})),
    # at 240 s the robot has been at the coffee maker for a minute, making it
    Submission(at_s=240, name="goto", request=TaskRequest(type="GoTo", owner="Bob", earliest_start_s=240,
                                                          latest_end_s=540, priority=1, params={"room": "Kitchen"})),
])  # fmt: skip


def test_the_weighed_policy_does_the_parcel_late_rather_than_cancel_it():
    p = parcel_late("weighed")
    late = [d for d in p.decisions if d.step == "done_late" and d.task_id == PARCEL]
    assert len(late) == 1
    reason = late[0].reason
    # what it weighed: 6 of the 60 minutes allowed, in priority 3, against cancelling it
    assert "is done 6 min late rather than cancelled" in reason
    assert "done 6 min late: loses 0.3" in reason and "cancel t1-DeliverParcel: loses 3.56" in reason
    assert not any(d.action in ("cancel", "reject") for d in p.decisions)
    assert p.last("parcel").state == "done" and p.last("vip").state == "done"
    trace = executed(p)
    assert [e.subtask_id for e in trace] == [f"{PARCEL}.pick", f"{VIP}.greet", f"{PARCEL}.drop"]
    assert trace[-1].late_s == 360 and trace[-1].end_s == 1080 + 360
    subtasks = [s for h in task_layer(p).pool.kept.tasks.values() for s in h.task.subtasks]
    assert validate(subtasks, OFFICE, RobotState(location="Home"), 0, trace) == []
    every_plan_valid(p)


def test_the_parcel_s_owner_is_told_how_late():
    p = parcel_late("weighed")
    told = [s for s in p.statuses if s.task_id == PARCEL and s.state in ("scheduled", "running")]
    late = [s for s in told if s.expected_late_s]
    assert late and all(s.expected_late_s == 360 and s.reason.endswith("expected 6 min late") for s in late)
    assert p.last("parcel").expected_late_s == 0  # done: the status says when, not how late it may be


def test_the_slides_policy_takes_the_late_plan_as_the_scheduler_found_it():
    p = parcel_late("slides")
    assert not any(d.step == "done_late" for d in p.decisions)  # nothing weighed
    assert hard_solves(p) == 0
    assert p.last("parcel").state == "done" and executed(p)[-1].late_s == 360
    assert any(s.expected_late_s == 360 for s in p.statuses if s.task_id == PARCEL)
    every_plan_valid(p)


def test_lateness_cheaper_than_turning_the_goto_away_is_taken():
    p = _parcel_and_goto(600)  # 2 of 10 minutes allowed: 0.6, against the GoTo's 1
    late = next(d for d in p.decisions if d.step == "done_late" and d.task_id == PARCEL)
    assert "done 2 min late: loses 0.6; cancel t2-GoTo: loses 1" in late.reason
    assert p.last("goto").state == "done" and executed(p)[-1].late_s == 120
    every_plan_valid(p)


def test_lateness_dearer_than_a_cancellation_cancels_and_says_what_it_weighed():
    p = _parcel_and_goto(120)  # as late as its hard end: as bad as cancelling the parcel (3)
    reject = next(d for d in p.decisions if d.action == "reject")
    assert reject.task_id == "t2-GoTo" and reject.step == "opportunity_cancel_new"
    assert "rather than t1-DeliverParcel done 2 min late, which loses 3" in reject.reason
    assert p.last("parcel").state == "done" and all(e.late_s == 0 for e in executed(p))
    assert hard_solves(p) >= 2  # the plan with every window hard, then the search's trials
    every_plan_valid(p)


def test_a_plan_as_late_as_before_is_not_weighed_again():
    p = parcel_late("weighed")
    # the VIP's event comes with the next state (one more reschedule, the same lateness): one weighing
    assert len([d for d in p.decisions if d.step == "done_late" and d.task_id is None]) == 1
    reschedules = [d for d in p.decisions if d.action == "reschedule" and d.step == ""]
    assert reschedules, "the event's reschedule"
    checks = hard_solves(p)
    assert 1 <= checks <= 6  # the plan with every window hard and the search's few trials, once


def test_a_cheap_errand_does_not_stop_a_coffee_half_made():
    r = WeighedRepair(kind="opportunity", tasks=[COFFEE, GOTO], current="coffee", running=True, new=("goto",),
                      cause="goto added", situation=HALF_MADE)  # fmt: skip
    # every alternative has a plan: postponing the make (interrupting it) costs 10 x 0.75 x 240/660
    labels = run(r, lambda t: True)
    assert r.chosen is not None and r.chosen.cancel == ("goto",) and not r.chosen.interrupt
    assert r.losses_said()["interrupt the current subtask"] == 2.73 and r.losses_said()["cancel goto"] == 1
    assert "weighed: interrupt the current subtask: loses 2.73" in r.chosen.reason
    assert labels[0] == "interrupt the current subtask"


def test_an_interruption_worth_less_than_the_new_task_is_taken_at_once():
    vip = view("vip", 10)
    errand = view("goto", 1)
    early = Situation(spent_s=30, whole_s=120)  # a GoTo a quarter done
    r = WeighedRepair(kind="opportunity", tasks=[errand, vip], current="goto", running=True, new=("vip",),
                      cause="vip added", situation=early)  # fmt: skip
    labels = run(r, lambda t: True)
    assert labels == ["interrupt the current subtask"]  # 0.19 < any cancellation: no more solves
    assert r.chosen is not None
    assert r.chosen.interrupt and r.chosen.cancel == ()


def test_a_vip_is_let_in_by_cancelling_a_lesser_errand_not_turned_away():
    mail, note = view("mail", 3), view("note", 2)
    vip = view("vip", 10)
    r = WeighedRepair(kind="opportunity", tasks=[mail, note, vip], new=("vip",), cause="vip added")

    def fits(t):  # the VIP fits once the note (2) is out
        return "vip" not in t.cancel and "note" in t.cancel or "vip" in t.cancel

    run(r, fits)
    assert r.chosen is not None and r.chosen.cancel == ("note",)
    assert r.losses_said()["cancel note"] == 2 + r.swap_margin and r.losses_said()["cancel vip"] == 10


def test_a_swap_that_cancels_more_than_it_lets_in_is_not_made():
    a, b, vip = view("a", 2), view("b", 2), view("vip", 10)
    r = WeighedRepair(kind="opportunity", tasks=[a, b, vip], new=("vip",), cause="vip added")
    run(r, lambda t: "vip" in t.cancel or {"a", "b"} <= set(t.cancel))  # the VIP needs both out
    assert r.chosen is not None
    assert r.chosen.cancel == ("vip",)


def test_a_person_seen_elsewhere_is_tried_before_anything_is_cancelled():
    note = view("note", 2)
    seen = Situation(relocations=(("note", "note.tell", "Kitchen"),))
    r = WeighedRepair(kind="opportunity", tasks=[note, GOTO], new=("goto",), cause="goto added", situation=seen)
    assert run(r, lambda t: t.relocate is not None) == ["relocate note.tell to Kitchen"]
    assert r.chosen is not None
    assert r.chosen.relocate == ("note.tell", "Kitchen") and r.chosen.step == "opportunity_relocate"


def test_an_interruption_whose_plan_drops_its_new_task_is_never_committed():
    r = WeighedRepair(kind="opportunity", tasks=[COFFEE, GOTO], current="coffee", running=True, new=("goto",),
                      cause="goto added", situation=Situation(spent_s=1, whole_s=660))  # fmt: skip
    while (trial := r.next()) is not None:
        planned = frozenset({"coffee"}) if trial.interrupt else frozenset({"coffee", "goto"})
        r.outcome(trial, True, planned)
    assert r.chosen is not None
    assert not r.chosen.interrupt and ("interrupt the current subtask", False) in [(t.label(), ok) for t, ok in r.tried]


def test_a_priority_1_goto_interrupts_the_coffee_under_the_slides_policy():
    # The reference, as documented (docs/policies.md): the make step is stopped
    # 60 s into its operation for the GoTo, and made again from the start.
    p = play(GOTO_WHILE_MAKING, office_options(), policy="slides")
    (stop,) = [d for d in p.decisions if d.action == "interrupt"]
    assert stop.t_s == 240 and stop.subtask_id == "t1-DeliverDrink.make" and stop.step == "opportunity_redo_subtask"
    assert measure(p).lost_s == 240  # the run of make: 180 s of travel and 60 s of making, thrown away
    assert p.last("coffee").state == "done" and p.last("goto").state == "done"


def test_the_weighed_policy_keeps_the_coffee_running():
    p = play(GOTO_WHILE_MAKING, office_options(), policy="weighed")
    assert [d for d in p.decisions if d.action == "interrupt"] == []
    make = [r for r in p.runs if r.subtask_id == "t1-DeliverDrink.make"]
    assert len(make) == 1 and make[0].start_s == 0 and make[0].outcome == "done"
    (no,) = [d for d in p.decisions if d.action == "reject"]
    assert no.task_id == "t2-GoTo" and "interrupt the current subtask: loses" in no.reason
    assert p.last("coffee").state == "done" and p.last("goto").state == "cancelled"
    assert "loses" in p.last("goto").reason  # the owner hears what was weighed
