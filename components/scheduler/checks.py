"""The slides' checks before solving, each failure named with its numbers.

- ``w_min_i + o_i + d(l^s_i, l^e_i) <= w_max_i``: the window holds the subtask.
  (The slides write ``<``; under our reading of the strict signs, a subtask
  may end exactly at its latest end: see docs/model.md.)
- ``c_i >= o_i + d(l^s_i, l^e_i)``: a cool-down long enough for the subtask
  that must end within it.

And two that the slides leave implicit but a robot meets at once: the window
has not already passed (it must still hold the subtask after the robot is
free), and the subtask's own travel is possible (no blocked path cuts it).
"""

from __future__ import annotations

from opportune.schemas.common import Error

from .problem import Problem, ceil_div


def precheck(p: Problem) -> list[Error]:
    errors: list[Error] = []
    u = p.time_unit_s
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
        # the slides' check is on the window itself, wherever now is
        wmin = ceil_div(s.earliest_start_s - p.now_s, u)
        need = wmin + p.operation[i] + inner
        if need > p.wmax[i]:
            errors.append(
                Error(
                    code="window_too_small",
                    detail=(
                        f"earliest start {wmin} + operation {p.operation[i]} + travel {inner} = {need} "
                        f"> latest end {p.wmax[i]} (units of {u} s from now)"
                    ),
                    where=where,
                )
            )
        elif max(p.wmin[i], p.origin_time) + p.operation[i] + inner > p.wmax[i]:
            errors.append(
                Error(
                    code="window_passed",
                    detail=(
                        f"the robot is free at {p.origin_time}; + operation {p.operation[i]} + travel {inner} "
                        f"> latest end {p.wmax[i]} (units of {u} s from now)"
                    ),
                    where=where,
                )
            )
        c = p.cooldown[i]
        if c is not None and c < p.operation[i] + inner:
            errors.append(
                Error(
                    code="cooldown_too_short",
                    detail=f"cool-down {c} < operation {p.operation[i]} + travel {inner} (units of {u} s)",
                    where=where,
                )
            )
    return errors
