"""No decision that buys nothing (issue 27, item 3): the two kinds of suspicious
decision recorded on random mornings played at 60x from outside, as rules of
the repair policies (scripted outcomes) and as the task core's wiring.

1. "room for nothing": a task interrupted to make room for another, which is
   then cancelled itself.  An interruption is taken only if the plan solved
   for it (its reply's entries) holds the task it was made for; and the next
   repair cancels the task it made room for only once every other was tried.
2. "interrupted, then cancelled": the interrupted task cancelled seconds later
   by the failure policy ("putting it back left no plan").  The next repair
   cancels it only once every other task was tried.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import pytest

from opportune.components.domain.building import find_map
from opportune.components.task import repair
from opportune.components.task.policy import Repair, TaskView, Trial
from opportune.components.task.weighed import Situation, WeighedRepair
from opportune.schemas.task import TaskRequest

from ..cores import World

POLICIES: list[type[Repair]] = [Repair, WeighedRepair]


def view(task_id: str, priority: int) -> TaskView:
    return TaskView(task_id=task_id, priority=priority, earliest_start_s=0, latest_end_s=3600)


def drive(search: Repair, feasible: Callable[[Trial], bool], planned: Callable[[Trial], frozenset[str]]) -> list[Trial]:
    tried = []
    while (trial := search.next()) is not None:
        tried.append(trial)
        search.outcome(trial, feasible(trial), planned(trial))
    return tried


# -- 1. room for nothing -------------------------------------------------------------------
@pytest.mark.parametrize("policy", POLICIES)
def test_an_interruption_whose_plan_leaves_out_the_new_task_is_not_taken(policy: type[Repair]) -> None:
    # The thermos (priority 5) runs; an escort (priority 3) arrives.  The interruption's trial
    # comes back with a plan that does not hold the escort: taking it would stop the thermos
    # for nothing.  The search goes on, and the escort is turned away without an interruption.
    tasks = [view("thermos", 5), view("escort", 3)]
    make: Callable[..., Repair] = (
        partial(WeighedRepair, situation=Situation(spent_s=30, whole_s=600)) if policy is WeighedRepair else policy
    )
    search = make(kind="opportunity", tasks=tasks, current="thermos", running=True, redoable=True,
                  new=("escort",), cause="escort added")  # fmt: skip
    drive(search, lambda t: True, lambda t: frozenset({"thermos"}) - set(t.cancel))
    assert search.chosen is not None
    assert not search.chosen.interrupt and search.chosen.cancel == ("escort",)
    interruptions = [(t, ok) for t, ok in search.tried if t.step == "opportunity_redo_subtask"]
    assert interruptions and not any(ok for _, ok in interruptions)


@pytest.mark.parametrize("policy", POLICIES)
def test_the_task_an_interruption_made_room_for_is_cancelled_last(policy: type[Repair]) -> None:
    # Seconds after the thermos was interrupted for the escort, a plan breaks (the robot
    # stopped later than the trial assumed).  The escort has the lowest priority, yet the
    # failure search cancels the note first, and a plan without the note keeps the escort.
    tasks = [view("thermos", 5), view("escort", 2), view("note", 3)]
    search = policy(kind="failure", tasks=tasks, current="thermos", running=False, redoable=True,
                    cause="a plan broke", protected=("thermos", "escort"))  # fmt: skip
    tried = drive(search, lambda t: "note" in t.cancel, lambda t: frozenset())
    assert tried[0].cancel == ("note",)
    assert search.chosen is not None and search.chosen.cancel == ("note",)


# -- 2. interrupted, then cancelled ------------------------------------------------------------
@pytest.mark.parametrize("policy", POLICIES)
def test_a_task_just_interrupted_is_cancelled_only_when_every_other_was_tried(policy: type[Repair]) -> None:
    # The interrupted coffee has the lowest priority; only cancelling it gives a plan.  Every
    # other task is tried out first (cumulatively), then the coffee; each other is put back.
    tasks = [view("coffee", 1), view("goto", 2), view("mail", 3), view("vip", 10)]
    search = policy(kind="failure", tasks=tasks, current="coffee", running=False, redoable=True,
                    cause="a plan broke", protected=("coffee", "vip"))  # fmt: skip
    tried = drive(search, lambda t: "coffee" in t.cancel, lambda t: frozenset())
    first_with_coffee = next(k for k, t in enumerate(tried) if "coffee" in t.cancel)
    assert set(tried[first_with_coffee - 1].cancel) == {"goto", "mail"}  # every unprotected task was out
    assert search.chosen is not None and search.chosen.cancel == ("coffee",)  # the others put back


@pytest.mark.parametrize("policy", POLICIES)
def test_without_an_interruption_the_slides_order_stands(policy: type[Repair]) -> None:
    tasks = [view("coffee", 1), view("goto", 2)]
    search = policy(kind="failure", tasks=tasks, cause="a plan broke")
    tried = drive(search, lambda t: True, lambda t: frozenset())
    assert tried[0].cancel == ("coffee",)


# -- the task core: an interruption protects its tasks in the next repair -------------------------
def test_the_core_hands_an_interruptions_tasks_to_the_next_repair_once() -> None:
    # tests/fixtures/message_needs_now.toml's case: a thermos under way, at 100 s a message
    # that fits only if the robot goes now.  The slides' step 1 interrupts the thermos.
    world = World(find_map("office"))
    world.submit(TaskRequest(type="DeliverThermos", owner="Alice", latest_end_s=3600, priority=5,
                             params={"person": "Alice"}))  # fmt: skip
    world.run(100)
    world.submit(TaskRequest(type="DeliverMessage", owner="Carol", earliest_start_s=100, latest_end_s=340,
                             priority=2, params={"person": "Bob"}))  # fmt: skip
    world.run(102)
    pool = world.task.pool
    assert any(type(c).__name__ == "InterruptSubtask" for c in world.commands)
    assert pool.seen.interrupted_for == ("t1-DeliverThermos", "t2-DeliverMessage")
    search = repair._search(pool, [], world.now)
    assert search.protected == ("t1-DeliverThermos", "t2-DeliverMessage")
    assert repair._search(pool, [], world.now).protected == ()  # the next repair's only
    pool.seen.interrupted_for, pool.seen.interrupted_at_s = ("t1-DeliverThermos",), 0
    assert repair._search(pool, [], repair.PROTECT_S + 1).protected == ()  # too long ago: its own causes


# -- cancelled within 60 s of starting: the recorded case, a trade and not a mistake ----------
def test_an_errand_started_seconds_before_a_worthier_request_is_cancelled_for_it() -> None:
    # Uniform morning 7 (`opportune bench policies --seed 7`), at 31:30: the robot leaves the
    # Kitchen to tell Grace a message in the Lab (priority 2, by 40:51; 8 minutes there);
    # 10 s later Alice asks for Grace to be escorted from the Lobby to the coffee maker
    # (priority 4, by 51:40).  Finishing the message first reaches the Lobby too late for
    # the escort (8 + 10 + 6 minutes), postponing it reaches the Lab after 40:51, and no
    # other task's place makes room: either the message or the escort.  The message is
    # cancelled 10 s after it started, the one case of the 12 mornings; turning the escort
    # away would lose 4 for 2.03, so the figure counts a trade, not a wrong decision.
    tasks = [view("message", 2), view("other-escort", 4), view("escort", 4)]
    search = WeighedRepair(kind="opportunity", tasks=tasks, current="message", running=True, redoable=False,
                           new=("escort",), cause="escort added", situation=Situation(spent_s=10, whole_s=500))  # fmt: skip
    plans: dict[tuple[str, ...], frozenset[str]] = {
        ("message",): frozenset({"other-escort", "escort"}),
        ("escort",): frozenset({"message", "other-escort"}),
    }
    drive(search, lambda t: t.cancel in plans, lambda t: plans.get(t.cancel, frozenset()))
    assert search.chosen is not None and search.chosen.cancel == ("message",) and search.chosen.interrupt
    assert search.losses_said() == {"interrupt the current subtask, cancel message": 2.03, "cancel escort": 4.0}
