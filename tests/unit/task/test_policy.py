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
    # then each cancelled task is tried back, the highest priority first: neither fits
    assert steps == ["failure_cancel_next:mail", "failure_cancel_next:mail,coffee",
                     "failure_cancel_next:mail", "failure_cancel_next:coffee"]  # fmt: skip
    assert r.chosen is not None and r.chosen.cancel == ("mail", "coffee")
    assert "lowest priority (5)" in r.chosen.why_of("coffee")
    assert "lowest priority (3)" in r.chosen.why_of("mail")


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
    assert r.chosen is not None
    assert r.chosen.cancel == ("narrow",) and "smallest window (500 s) overlapping another" in r.chosen.reason


def test_failure_cancelling_the_running_task_interrupts_it():
    r = Repair(kind="failure", tasks=[COFFEE, VIP], current="coffee", running=True, cause="timeout")
    run(r, default=True)
    assert r.chosen is not None
    assert r.chosen.cancel == ("coffee",) and r.chosen.interrupt


def test_opportunity_step_1_redoes_the_current_subtask_later():
    r = Repair(
        kind="opportunity", tasks=[COFFEE, VIP], current="coffee", running=True, redoable=True, new=("vip",)
    )
    assert run(r, {"opportunity_redo_subtask": True}) == ["opportunity_redo_subtask"]
    assert r.chosen is not None
    assert r.chosen.interrupt and r.chosen.redo_task is None and r.chosen.cancel == ()


def test_opportunity_step_2_redoes_the_whole_task():
    r = Repair(
        kind="opportunity", tasks=[COFFEE, VIP], current="coffee", running=True, redoable=True, new=("vip",)
    )
    steps = run(r, {"opportunity_redo_task": True})
    assert steps == ["opportunity_redo_subtask", "opportunity_redo_task"]
    assert r.chosen is not None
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
    assert r.gains_said() == {"cancel coffee": 10, "cancel vip": 5}
    assert r.chosen is not None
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
    assert r.gains_said() == {"cancel coffee": 10, "cancel vip": 20}
    assert r.chosen is not None
    assert r.chosen.cancel == ("vip",) and not r.chosen.interrupt


def test_opportunity_step_3_at_equal_gain_keeps_the_task_under_way():
    even = view("coffee", 10, 0, 900)
    r = Repair(kind="opportunity", tasks=[even, VIP], current="coffee", running=True, new=("vip",))
    run(r, {"opportunity_cancel_current": True, "opportunity_cancel_new": True})
    assert r.chosen is not None
    assert r.chosen.cancel == ("vip",)


def test_opportunity_step_3_only_feasible_alternatives_compete():
    r = Repair(kind="opportunity", tasks=[COFFEE, VIP], current="coffee", running=True, new=("vip",))
    run(r, {"opportunity_cancel_new": True})  # cancelling the coffee alone is no plan
    assert r.chosen is not None
    assert r.gains_said() == {"cancel vip": 5} and r.chosen.cancel == ("vip",)


def test_opportunity_with_nothing_left_falls_back_to_cancelling_as_for_a_failure():
    r = Repair(kind="opportunity", tasks=[COFFEE, VIP, MAIL], current="coffee", running=True, new=("vip",))
    steps = run(r, {"failure_cancel_next:mail,coffee": True})
    assert steps[-4:-2] == ["failure_cancel_next:mail", "failure_cancel_next:mail,coffee"]
    assert r.chosen is not None
    assert r.chosen.cancel == ("mail", "coffee") and r.chosen.interrupt  # the coffee runs: stopped


def test_a_repair_with_nothing_to_try_gives_up():
    r = Repair(kind="failure", tasks=[COFFEE], cause="x")
    assert run(r) == ["failure_cancel_next:coffee"] and r.chosen is None and r.next() is None


def test_gain_is_the_sum_of_the_priorities_left():
    assert gain([COFFEE, VIP, MAIL], ["vip"]) == 8


def test_failure_puts_back_each_cancelled_task_highest_priority_first_and_keeps_what_fits():
    # The mission of issue 19: five cancelled (2, 4, 5, 5, 7) where two (the 7
    # and one 5) were enough.  Feasible exactly when t7 and one of the fives are out.
    tasks = [view("p2", 2, 0, 900), view("p4", 4, 0, 900), view("p5a", 5, 0, 900, since=1),
             view("p5b", 5, 0, 900, since=2), view("p7", 7, 0, 900), view("p9", 9, 0, 900)]  # fmt: skip
    answered: list[tuple[str, ...]] = []

    def fits(cancel: tuple[str, ...]) -> bool:
        return "p7" in cancel and ("p5a" in cancel or "p5b" in cancel)

    r = Repair(kind="failure", tasks=tasks, cause="path Lobby-Corridor1 blocked")
    while (trial := r.next()) is not None:
        answered.append(trial.cancel)
        r.outcome(trial, fits(trial.cancel))
    assert r.chosen is not None and set(r.chosen.cancel) == {"p7", "p5b"}
    # cumulative cancelling first, up to the first plan ...
    assert answered[:5] == [("p2",), ("p2", "p4"), ("p2", "p4", "p5b"), ("p2", "p4", "p5b", "p5a"),
                            ("p2", "p4", "p5b", "p5a", "p7")]  # fmt: skip
    # ... then each put back, the highest priority first (p7, then the fives, the older first, p4, p2)
    restored = [t.restores for t, _ in r.tried if t.restores]
    assert restored == ["p7", "p5a", "p5b", "p4", "p2"]
    # the decision lists what was tried; each cancelled task says why it was chosen
    lines = r.tried_lines()
    assert len(lines) == 10 and lines[0] == "cancel p2: no plan"
    assert lines[5] == "put back p7, cancel p2, p4, p5b, p5a: no plan"
    assert "put back p5a, cancel p2, p4, p5b, p7: a plan" in lines
    assert "lowest priority (7); putting it back left no plan" in r.chosen.why_of("p7")
    assert "lowest priority (5)" in r.chosen.why_of("p5b") and "putting it back left no plan" in r.chosen.why_of("p5b")
    assert r.chosen.why_of("p7") != r.chosen.why_of("p5b")
    assert "p2, p4, p5a put back" in r.chosen.reason or "p5a, p4, p2 put back" in r.chosen.reason
    # the plan that carries it out is the last one the scheduler found
    assert r.solved is not None and r.solved.cancel == r.chosen.cancel and (r.solved, True) in r.tried


def test_a_single_cancellation_needs_no_putting_back():
    r = Repair(kind="failure", tasks=[COFFEE, VIP, MAIL], cause="timeout")
    assert run(r, {"failure_cancel_next:mail": True}) == ["failure_cancel_next:mail"]
    assert r.chosen is not None
    assert r.chosen == r.solved and r.chosen.cancel == ("mail",)
