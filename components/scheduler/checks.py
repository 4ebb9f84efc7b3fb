"""The slides' checks before solving, each failure named with its numbers.

- ``w_min_i + o_i + d(l^s_i, l^e_i) <= w_max_i``: the window holds the subtask.
  (The slides write ``<``; under our reading of the strict signs, a subtask
  may end exactly at its latest end: see docs/model.md.)
- ``c_i >= o_i + d(l^s_i, l^e_i)``: a cool-down long enough for the subtask
  that must end within it.

And two that the slides leave implicit but a robot meets at once: the window
has not already passed (it must still hold the subtask after the robot is
free), and the subtask's own travel is possible (no blocked path cuts it).
A window on the service start counts: the work cannot end before its ready
time plus the work, and a latest service start must not have passed when
the robot is free.
"""

from __future__ import annotations

from opportune.components.runtime.clock import format_mission
from opportune.schemas.common import Error

from .problem import Problem, ceil_div


def precheck(p: Problem) -> list[Error]:
    errors: list[Error] = []
    u = p.time_unit_s
    step = f" (the scheduler counts in steps of {u} s)" if u > 1 else ""
    for i, s in enumerate(p.subtasks):
        inner = p.inner(i)
        where = f"subtask {s.id}"
        if inner is None:
            errors.append(
                Error(
                    code="unreachable",
                    detail=f"no open path from {s.start_location} to {s.end_location}",
                    where=where,
                )
            )
            continue
        # Said in seconds and mission times, never in units: people read these
        # as the reason their task was cancelled (absolute times as "mission
        # h:mm:ss", which a client that knows the time zone annotates).
        work = f"operation {p.operation[i] * u} s + travel {inner * u} s"
        # the slides' check is on the window itself, wherever now is
        wmin = ceil_div(s.earliest_start_s - p.now_s, u)
        since = "earliest start"
        if s.earliest_service_s is not None and s.earliest_service_s > s.earliest_start_s:
            wmin, since = ceil_div(s.earliest_service_s - p.now_s, u), "earliest service start"
        need = wmin + p.operation[i] + inner
        ready = p.ready[i] if p.ready else 0
        if need > p.wmax[i]:
            errors.append(
                Error(
                    code="window_too_small",
                    detail=(
                        f"the window is too small: from its {since}, {_at(p, wmin)}, {work} "
                        f"end at {_at(p, need)}, after its latest end, {_latest(p, i)}{step}"
                    ),
                    where=where,
                )
            )
        elif max(p.wmin[i], p.origin_time, ready) + p.operation[i] + inner > p.wmax[i]:
            end = max(p.wmin[i], p.origin_time, ready) + p.operation[i] + inner
            errors.append(
                Error(
                    code="window_passed",
                    detail=(
                        f"too late: the robot is free at {_at(p, p.origin_time)}, and {work} end at "
                        f"{_at(p, end)}, after its latest end, {_latest(p, i)}{step}"
                    ),
                    where=where,
                )
            )
        by = p.serve_by[i] if p.serve_by else None
        if by is not None and max(p.wmin[i], p.origin_time) > by:
            errors.append(
                Error(
                    code="service_window_passed",
                    detail=(
                        f"too late: the robot cannot set off before {_at(p, max(p.wmin[i], p.origin_time))}, "
                        f"after its latest service start, {_at(p, by)}{step}"
                    ),
                    where=where,
                )
            )
        c = p.cooldown[i]
        if c is not None and c < p.operation[i] + inner:
            errors.append(
                Error(
                    code="cooldown_too_short",
                    detail=f"cool-down {c * u} s < {work}{step}",
                    where=where,
                )
            )
    return errors


def _latest(p: Problem, i: int) -> str:
    """The latest end of subtask i: its own, exact, unless a cool-down narrowed it."""
    own = p.subtasks[i].latest_end_s
    if p.wmax[i] == (own - p.now_s) // p.time_unit_s:
        return f"mission {format_mission(max(0, own))}"
    return _at(p, p.wmax[i])


def _at(p: Problem, t_units: int) -> str:
    """A time of the problem as people say it: ``mission 7:00``."""
    return f"mission {format_mission(max(0, p.to_seconds(t_units)))}"
