"""The policies ``opportune bench policies`` compares the slides' with, beside
the improved one (components/task/weighed.py):

- ``cancel-lowest``: reschedule, and when no plan exists cancel the lowest
  priority first (the slides' failure step) for every event, opportunities
  too: no interrupting, no redoing;
- ``never-interrupt``: the slides' policy without its interrupting steps: the
  running subtask always runs to its end (its task is never the one
  cancelled); a new task that does not fit is cancelled, else the lowest
  priority;
- ``greedy``: what simpler executives do: each new task is inserted at its
  cheapest place in the order in force, which is never reordered
  (:func:`greedy_solve` stands in for the scheduler); a new task with no place
  is turned away, and after a failure the lowest priority goes.

Bench code: a deployment chooses between the slides' policy and the weighed
one (the task layer's ``policy``), not these.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import msgspec

from opportune.components.scheduler.checks import precheck
from opportune.components.scheduler.problem import Problem, build_problem
from opportune.components.scheduler.solve import Grid
from opportune.components.scheduler.timing import cost, earliest_times
from opportune.components.task.policy import Repair, TaskView, Trial, failure_order
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import Optimal, SolveReply, SolveRequest, TimeLimitFeasible


class CancelLowest(Repair):
    """Every event handled as a failure: cancel the lowest priority first."""

    def next(self) -> Trial | None:
        self.kind = "failure"
        return super().next()


class NeverInterrupt(Repair):
    """The slides' policy, its interrupting steps left out."""

    def _opportunity(self) -> list[Trial]:
        new = tuple(n for n in self.new if n != self.current)
        if not new:
            return []
        return [Trial(step="opportunity_cancel_new", cancel=new,
                      reason=f"{self.cause}: {', '.join(new)} cannot be fitted in without interrupting")]  # fmt: skip

    def _rank(self, tasks: Sequence[TaskView]) -> list[TaskView]:
        return [t for t in failure_order(tasks) if not (self.running and t.task_id == self.current)]


class GreedyRepair(Repair):
    """A new task with no place is turned away; after a failure, the lowest priority goes."""

    def _opportunity(self) -> list[Trial]:
        new = tuple(self.new)
        if not new:
            return []
        return [Trial(step="opportunity_cancel_new", cancel=new,
                      reason=f"{self.cause}: {', '.join(new)} has no place in the order in force")]  # fmt: skip


def greedy_solve(request: SolveRequest) -> SolveReply:
    """The order in force (the request's hint) kept as it is, each new task's
    subtasks inserted one by one at the place that adds least to
    ``sum p_i e_i``; no plan when the order in force no longer holds or a new
    subtask has no place."""
    t0 = time.perf_counter()
    grid = Grid(request.options.time_unit_s, request.now_s)
    p = build_problem(request.subtasks, request.map, request.state, request.now_s, request.options,
                      request.completed)  # fmt: skip
    errors = precheck(p)
    if errors:
        return _for(request, grid.check_failed("checks failed", errors))
    index = {s.id: k for k, s in enumerate(p.subtasks)}
    order = [index[h] for h in request.hint if h in index]
    if order and earliest_times(p, order) is None:
        return _for(request, grid.infeasible("the order in force no longer holds", "greedy"))
    for k in range(p.n):
        if k in order:
            continue
        best = _cheapest(p, order, k)
        if best is None:
            return _for(request, grid.infeasible(f"no place for {p.subtasks[k].id}", "greedy"))
        order = best
    if not order:
        return _for(request, grid.scheduled(Optimal, 0, detail="nothing to schedule", method="greedy"))
    return _reply(p, order, time.perf_counter() - t0, request.request_id)


def _for(request: SolveRequest, reply: SolveReply) -> SolveReply:
    return msgspec.structs.replace(reply, request_id=request.request_id)


def _cheapest(p: Problem, order: list[int], k: int) -> list[int] | None:
    dep = p.depends[k]
    first = order.index(dep) + 1 if dep is not None and dep in order else 0
    best: tuple[int, list[int]] | None = None
    for at in range(first, len(order) + 1):
        trial = [*order[:at], k, *order[at:]]
        times = earliest_times(p, trial)
        if times is not None and (best is None or cost(p, trial, times[1]) < best[0]):
            best = (cost(p, trial, times[1]), trial)
    return None if best is None else best[1]


def _reply(p: Problem, order: list[int], took_s: float, request_id: str) -> SolveReply:
    times = earliest_times(p, order)
    assert times is not None
    starts, ends = times
    entries = [
        ScheduledSubtask(subtask_id=p.subtasks[k].id, task_id=p.subtasks[k].task_id, start_s=p.to_seconds(s),
                         end_s=p.to_seconds(e), start_location=p.subtasks[k].start_location,
                         end_location=p.subtasks[k].end_location, priority=p.priority[k])  # fmt: skip
        for k, s, e in zip(order, starts, ends, strict=True)
    ]
    return TimeLimitFeasible(detail="greedy insertion (no optimality claimed)", objective=cost(p, order, ends),
                             entries=entries, method="greedy", solve_time_s=took_s, time_unit_s=p.time_unit_s,
                             now_s=p.now_s, request_id=request_id)  # fmt: skip
