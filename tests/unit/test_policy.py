"""The repair policy core driven with scripted solve outcomes: every branch of
the slides' policy, the tie-breaks and the gain comparison."""

from __future__ import annotations

from opportune.components.task.policy import Repair, TaskView, failure_order, gain


def view(task_id: str, priority: int, start: int, end: int, since: int = 0) -> TaskView:
    return TaskView(
        task_id=task_id, priority=priority, earliest_start_s=start, latest_end_s=end, since_s=since
    )


def run(repair: Repair, feasible: dict[str, bool] | None = None, default: bool = False) -> list[str]:
    """Answer each trial (feasible by its step, or by what it cancels) until settled."""
    feasible = feasible or {}
    steps = []
    while (trial := repair.next()) is not None:
        key = trial.step + (":" + ",".join(trial.cancel) if trial.cancel else "")
        steps.append(key)
        repair.outcome(trial, feasible.get(key, feasible.get(trial.step, default)))
    return steps


COFFEE = view("coffee", 5, 0, 900)
VIP = view("vip", 10, 300, 900, since=300)
MAIL = view("mail", 3, 0, 3600)


def test_failure_cancels_the_lowest_priority_first_and_repeats_until_a_plan_exists():
    r = Repair(kind="failure", tasks=[COFFEE, VIP, MAIL], cause="path blocked")
    steps = run(r, {"failure_cancel_next:mail,coffee": True})
    assert steps == ["failure_cancel_next:mail", "failure_cancel_next:mail,coffee"]
    assert r.chosen is not None and r.chosen.cancel == ("mail", "coffee")
    assert "lowest priority (5)" in r.chosen.reason


def test_failure_tie_break_is_the_smallest_window_that_overlaps_another():
    wide = view("wide", 2, 0, 5000)
    narrow = view("narrow", 2, 100, 600)
    alone = view("alone", 2, 9000, 9100)  # smallest window, but it overlaps nobody
    other = view("other", 7, 0, 1000)
    assert [t.task_id for t in failure_order([wide, narrow, alone, other])] == [
        "narrow",
        "wide",
        "alone",
        "other",
    ]
    r = Repair(kind="failure", tasks=[wide, narrow, alone, other], cause="timeout")
    run(r, default=True)
    assert r.chosen.cancel == ("narrow",) and "smallest window (500 s) overlapping another" in r.chosen.reason


def test_failure_cancelling_the_running_task_interrupts_it():
    r = Repair(kind="failure", tasks=[COFFEE, VIP], current="coffee", running=True, cause="timeout")
    run(r, default=True)
    assert r.chosen.cancel == ("coffee",) and r.chosen.interrupt


def test_opportunity_step_1_redoes_the_current_subtask_later():
    r = Repair(
        kind="opportunity", tasks=[COFFEE, VIP], current="coffee", running=True, redoable=True, new=("vip",)
    )
    assert run(r, {"opportunity_redo_subtask": True}) == ["opportunity_redo_subtask"]
    assert r.chosen.interrupt and r.chosen.redo_task is None and r.chosen.cancel == ()


def test_opportunity_step_2_redoes_the_whole_task():
    r = Repair(
        kind="opportunity", tasks=[COFFEE, VIP], current="coffee", running=True, redoable=True, new=("vip",)
    )
    steps = run(r, {"opportunity_redo_task": True})
    assert steps == ["opportunity_redo_subtask", "opportunity_redo_task"]
    assert r.chosen.redo_task == "coffee" and r.chosen.interrupt


def test_opportunity_skips_redoing_a_task_with_nothing_done():
    r = Repair(
        kind="opportunity", tasks=[COFFEE, VIP], current="coffee", running=True, redoable=False, new=("vip",)
    )
    steps = run(r, {"opportunity_cancel_new": True})
    assert "opportunity_redo_task" not in steps


def test_opportunity_step_3_keeps_the_larger_gain_cancel_the_current_task():
    r = Repair(
        kind="opportunity", tasks=[COFFEE, VIP], current="coffee", running=True, redoable=True, new=("vip",)
    )
    steps = run(r, {"opportunity_cancel_current": True, "opportunity_cancel_new": True})
    assert steps[-2:] == ["opportunity_cancel_current:coffee", "opportunity_cancel_new:vip"]
    assert r.gains == {"cancel coffee": 10, "cancel vip": 5}
    assert r.chosen.cancel == ("coffee",) and r.chosen.interrupt


def test_opportunity_step_3_keeps_the_larger_gain_cancel_the_new_task():
    big_coffee = view("coffee", 20, 0, 900)
    r = Repair(
        kind="opportunity",
        tasks=[big_coffee, VIP],
        current="coffee",
        running=True,
        redoable=True,
        new=("vip",),
    )
    run(r, {"opportunity_cancel_current": True, "opportunity_cancel_new": True})
    assert r.gains == {"cancel coffee": 10, "cancel vip": 20}
    assert r.chosen.cancel == ("vip",) and not r.chosen.interrupt


def test_opportunity_step_3_at_equal_gain_keeps_the_task_under_way():
    even = view("coffee", 10, 0, 900)
    r = Repair(kind="opportunity", tasks=[even, VIP], current="coffee", running=True, new=("vip",))
    run(r, {"opportunity_cancel_current": True, "opportunity_cancel_new": True})
    assert r.chosen.cancel == ("vip",)


def test_opportunity_step_3_only_feasible_alternatives_compete():
    r = Repair(kind="opportunity", tasks=[COFFEE, VIP], current="coffee", running=True, new=("vip",))
    run(r, {"opportunity_cancel_new": True})  # cancelling the coffee alone is no plan
    assert r.gains == {"cancel vip": 5} and r.chosen.cancel == ("vip",)


def test_opportunity_with_nothing_left_falls_back_to_cancelling_as_for_a_failure():
    r = Repair(kind="opportunity", tasks=[COFFEE, VIP, MAIL], current="coffee", running=True, new=("vip",))
    steps = run(r, {"failure_cancel_next:mail,coffee": True})
    assert steps[-2:] == ["failure_cancel_next:mail", "failure_cancel_next:mail,coffee"]


def test_a_repair_with_nothing_to_try_gives_up():
    r = Repair(kind="failure", tasks=[COFFEE], cause="x")
    assert run(r) == ["failure_cancel_next:coffee"] and r.chosen is None and r.next() is None


def test_gain_is_the_sum_of_the_priorities_left():
    assert gain([COFFEE, VIP, MAIL], ["vip"]) == 8
