"""Generated pools as the scheduler's problems, and an order's schedule at its earliest times."""

from __future__ import annotations

from collections.abc import Sequence

from opportune.components.bench.generate import GeneratedPool, PoolClass, PoolGenerator
from opportune.components.scheduler.problem import Problem, build_problem
from opportune.components.scheduler.timing import earliest_times
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import SolveOptions

GEN = PoolGenerator()
KINDS: tuple[PoolClass, ...] = ("office", "wide")
SMALL = [(size, seed, kind) for kind in KINDS for size in (4, 5, 6, 7) for seed in range(4)]


def problem_of(size: int, seed: int, kind: PoolClass) -> tuple[GeneratedPool, Problem]:
    pool = GEN.pool(size, seed, kind)
    return pool, build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())


def entries_of(p: Problem, order: Sequence[int]) -> list[ScheduledSubtask]:
    times = earliest_times(p, order)
    assert times is not None
    return [
        ScheduledSubtask(
            subtask_id=p.subtasks[k].id,
            task_id=p.subtasks[k].task_id,
            start_s=p.to_seconds(s),
            end_s=p.to_seconds(e),
            start_location=p.subtasks[k].start_location,
            end_location=p.subtasks[k].end_location,
            priority=p.priority[k],
            late_s=max(0, p.to_seconds(e) - p.subtasks[k].latest_end_s),  # a soft window's lateness
        )
        for k, s, e in zip(order, *times, strict=True)
    ]
