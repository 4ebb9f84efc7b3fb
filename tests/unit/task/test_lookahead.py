"""The look-ahead policy (components/task/lookahead.py, history.py, issue 27 item 4): futures
sampled from the history's rates by hour, type and owner; what a plan leaves room for; an
alternative chosen by the futures' votes, where the weighed policy would choose otherwise."""

from __future__ import annotations

import random
from collections.abc import Callable
from functools import partial

from opportune.components.domain.building import find_map
from opportune.components.domain.travel import TravelMap
from opportune.components.task.history import Arrival, Future, History, room_for
from opportune.components.task.lookahead import LookaheadRepair, Outlook, sample_futures
from opportune.components.task.policy import TaskView
from opportune.components.task.weighed import WeighedRepair
from opportune.schemas.schedule import ScheduledSubtask

TRAVEL = TravelMap(find_map("office"))  # Home -> Kitchen 120 s, Home -> Office103 300 s


def arrival(t_s: int, kind: str = "GoTo", owner: str = "Bob") -> Arrival:
    return Arrival(t_s=t_s, type=kind, owner=owner, priority=5, lead_s=0, span_s=900,
                   chain=(("Kitchen", "Kitchen", 60),))  # fmt: skip


def entry(task_id: str, start: int, end: int, where: str = "Office103") -> ScheduledSubtask:
    return ScheduledSubtask(subtask_id=f"{task_id}.1", task_id=task_id, start_s=start, end_s=end,
                            start_location=where, end_location=where, priority=1)  # fmt: skip


def test_futures_come_at_the_history_s_hours_and_rates():
    # Ten mornings, each with two of Bob's GoTos in the first hour and none after.
    history = History(tuple(arrival(600 + k) for k in range(20)), days=10)
    assert history.rate(0) == {("GoTo", "Bob"): 2.0} and history.rate(1) == {}
    rng = random.Random(1)
    counts = [len(history.sample(0, 3600, rng)) for _ in range(400)]
    assert 1.8 < sum(counts) / len(counts) < 2.2  # Poisson, two an hour
    later = [history.sample(3600, 3600, rng) for _ in range(50)]
    assert all(f == [] for f in later)  # nobody asks in the second hour
    f = history.sample(0, 3600, random.Random(2))
    assert all(0 < x.arrival_s <= 3600 and x.latest_s - x.earliest_s == 900 for x in f)
    assert sample_futures(history, 0, 7) == sample_futures(history, 0, 7)  # the same seed, the same futures


def test_a_plan_leaves_room_for_what_fits_in_its_gaps():
    soon = Future(arrival_s=0, earliest_s=0, latest_s=300, priority=4, chain=(("Kitchen", "Kitchen", 60),))
    assert room_for([], "Home", 0, [soon], TRAVEL) == 4  # 120 s there, 60 s of work: by 180 s
    busy = [entry("t1", 100, 1000)]  # Office103 from 100 s: no time for the Kitchen first
    assert room_for(busy, "Home", 0, [soon], TRAVEL) == 0
    after = [entry("t1", 0, 60, where="Kitchen")]  # done in the Kitchen at 60 s, free after
    assert room_for(after, "Kitchen", 0, [soon], TRAVEL) == 4


def test_the_futures_vote_for_the_plan_that_leaves_room():
    # A long job in Office103 ("new", priority 3) arrives while "cur" (priority 4, not started)
    # waits: one of them must go.  Turning "new" away keeps the robot in Office103 for the
    # next half hour ("cur"'s plan); cancelling "cur" leaves it free.  The history says
    # priority-5 errands to the Kitchen keep coming, six an hour: the look-ahead cancels
    # "cur" and keeps room for them; the weighed policy, which does not look ahead, turns
    # "new" away (it loses 3 rather than 4).
    history = History(tuple(arrival(60 * k) for k in range(60)), days=10)
    plans: dict[tuple[str, ...], list[ScheduledSubtask]] = {
        ("new",): [entry("cur", 0, 1800)],
        ("cur",): [entry("new", 0, 300)],
    }
    tasks = [TaskView("cur", 4, 0, 3600), TaskView("new", 3, 0, 3600)]

    def decide(policy: Callable[..., WeighedRepair]) -> tuple[str, ...]:
        search = policy(kind="opportunity", tasks=tasks, current="cur", running=False, redoable=False,
                        new=("new",), cause="new added", swap_margin=0.0)  # fmt: skip
        while (trial := search.next()) is not None:
            ok = trial.cancel in plans and not trial.interrupt
            if ok and isinstance(search, LookaheadRepair):
                search.seen_plan(trial, plans[trial.cancel])
            search.outcome(trial, ok, frozenset())
        assert search.chosen is not None
        return search.chosen.cancel

    outlook = Outlook(futures=sample_futures(history, 0, 3), travel=TRAVEL, here="Home", now=0)
    assert decide(partial(LookaheadRepair, outlook=outlook)) == ("cur",)
    assert decide(WeighedRepair) == ("new",)
    assert decide(LookaheadRepair) == ("new",)  # no history: the weighed policy's choice
