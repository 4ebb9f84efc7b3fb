"""Lateness weighed (components/task/lateness.py): a share of what may be late in the task's priority, weighed
again only when new or much greater."""

from __future__ import annotations

from opportune.components.bench.play import Played, play
from opportune.components.task.lateness import (
    ALLOWANCE_S,
    allowance_s,
    hardened,
    late_by_task,
    late_loss,
    minutes_late,
    newly_late,
)
from opportune.components.world.scenario import find_scenario
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import SolveOptions
from tests.unit.cores import task_layer

OPTIONS = SolveOptions(time_limit_s=2.0, gap=0.05)


PARCEL, VIP = "t1-DeliverParcel", "t2-AttendVIP"


def parcel_late(policy: str) -> Played:
    return play(find_scenario("parcel_late"), OPTIONS, policy=policy, horizon_s=5000)


# -- the pure parts -------------------------------------------------------------
def _entry(task: str, late: int) -> ScheduledSubtask:
    return ScheduledSubtask(subtask_id=f"{task}.x", task_id=task, start_s=0, end_s=60, start_location="Home",
                            end_location="Home", priority=3, late_s=late)  # fmt: skip


def test_lateness_is_weighed_as_a_share_of_what_may_be_late_in_the_task_s_priority():
    p = play(find_scenario("parcel_late"), OPTIONS, horizon_s=10)
    parcel = task_layer(p).pool.kept.tasks[PARCEL].task
    assert allowance_s(parcel) == 3600  # the catalog's max_late_s
    assert late_by_task([_entry("a", 0), _entry("b", 60), _entry("b", 360)]) == {"b": 360}
    assert late_loss({PARCEL: 360}, {PARCEL: parcel}) == 0.3  # 3 x 360 / 3600
    assert late_loss({PARCEL: 7200}, {PARCEL: parcel}) == 3.0  # past the allowance: as bad as cancelled
    assert all(s.late_cost_per_min is None and s.latest_end_hard_s is None for s in hardened(parcel.subtasks))
    assert ALLOWANCE_S == 3600


def test_only_new_or_much_greater_lateness_is_weighed_again():
    assert newly_late({"a": 60}, {}) == ["a"]
    assert newly_late({"a": 400}, {"a": 360}) == []
    assert newly_late({"a": 700}, {"a": 360}) == ["a"]
    assert minutes_late(0) == 0 and minutes_late(20) == 1 and minutes_late(360) == 6
