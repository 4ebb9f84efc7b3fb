"""Structural checks of a set of subtasks against a map.

These are input errors (the pool cannot even be stated): unknown
locations, duplicate ids, a dependency on a missing subtask, a dependency
cycle, a cool-down without a dependency, a reversed window (or window on the
service start).  The scheduler's
numeric checks (a window too small for its subtask) come later, in
:mod:`opportune.components.scheduler.checks`.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

from opportune.schemas.common import Error
from opportune.schemas.map import Map
from opportune.schemas.task import Subtask, TaskRequest


def check_subtasks(
    subtasks: Sequence[Subtask], building: Map, where: str = "subtasks", outside: Collection[str] = ()
) -> list[Error]:
    """Every structural fault of ``subtasks``; ``outside`` names subtasks that
    are not in the list but may be depended on (done, or running)."""
    errors: list[Error] = []
    known = {loc.name for loc in building.locations}
    ids: dict[str, int] = {}
    for k, s in enumerate(subtasks):
        place = f"{where}[{k}] ({s.id})"
        if s.id in ids:
            errors.append(
                Error(code="duplicate_subtask", detail=f"subtask id {s.id!r} is used twice", where=place)
            )
        ids[s.id] = k
        for field, loc in (("start_location", s.start_location), ("end_location", s.end_location)):
            if loc not in known:
                errors.append(
                    Error(
                        code="unknown_location",
                        detail=f"unknown location {loc!r} in map {building.name}",
                        where=f"{place}.{field}",
                    )
                )
        if s.latest_end_s <= s.earliest_start_s:
            errors.append(
                Error(
                    code="reversed_window",
                    detail=f"latest end {s.latest_end_s} s is not after earliest start {s.earliest_start_s} s",
                    where=f"{place}.latest_end_s",
                )
            )
        if s.latest_end_hard_s is not None and s.late_cost_per_min is None:
            errors.append(
                Error(
                    code="hard_end_without_soft_window",
                    detail="latest_end_hard_s bounds a soft window, but late_cost_per_min is not set",
                    where=f"{place}.latest_end_hard_s",
                )
            )
        elif s.latest_end_hard_s is not None and s.latest_end_hard_s < s.latest_end_s:
            errors.append(
                Error(
                    code="hard_end_before_latest_end",
                    detail=f"hard latest end {s.latest_end_hard_s} s is before the latest end {s.latest_end_s} s",
                    where=f"{place}.latest_end_hard_s",
                )
            )
        errors.extend(service_window_errors(s, place))
        if s.cooldown_s is not None and s.depends_on is None:
            errors.append(
                Error(
                    code="cooldown_without_dependency",
                    detail="a cool-down is measured from the subtask depended on, but depends_on is empty",
                    where=f"{place}.cooldown_s",
                )
            )
    for k, s in enumerate(subtasks):
        if s.depends_on is not None and s.depends_on not in ids and s.depends_on not in outside:
            errors.append(
                Error(
                    code="unknown_dependency",
                    detail=f"depends on {s.depends_on!r}, which is not in the pool",
                    where=f"{where}[{k}] ({s.id}).depends_on",
                )
            )
        if s.depends_on == s.id:
            errors.append(
                Error(
                    code="dependency_cycle",
                    detail="a subtask cannot depend on itself",
                    where=f"{where}[{k}] ({s.id}).depends_on",
                )
            )
    errors.extend(_cycles(subtasks, ids, where))
    return errors


def service_window_errors(s: Subtask | TaskRequest, place: str) -> list[Error]:
    """The window on the service start must be a window, and reachable: the robot
    cannot arrive before it sets off.  A subtask's, or a request's before the catalog
    gives it to the serving subtask (catalog.py): the same check, the same words."""
    first, last = s.earliest_service_s, s.latest_service_s
    if last is None:
        return []
    if first is not None and last < first:
        return [Error(code="reversed_service_window",
                      detail=f"latest service start {last} s is before earliest service start {first} s",
                      where=f"{place}.latest_service_s")]  # fmt: skip
    if last < s.earliest_start_s:
        return [Error(code="service_before_window",
                      detail=f"latest service start {last} s is before the earliest start {s.earliest_start_s} s: "
                      "the robot cannot arrive before it sets off",
                      where=f"{place}.latest_service_s")]  # fmt: skip
    return []


def _cycles(subtasks: Sequence[Subtask], ids: dict[str, int], where: str) -> list[Error]:
    """Each subtask depends on at most one other, so a cycle is found by
    walking the chain of ``depends_on`` from every subtask."""
    parent = {s.id: s.depends_on for s in subtasks}
    reported: set[str] = set()
    errors: list[Error] = []
    for s in subtasks:
        seen: list[str] = []
        node: str | None = s.id
        while node is not None and node in parent and node not in seen:
            seen.append(node)
            node = parent[node]
        if node is not None and node in seen:
            cycle = seen[seen.index(node) :]
            key = min(cycle)
            if key not in reported and len(cycle) > 1:
                reported.add(key)
                chain = " -> ".join([*cycle, cycle[0]])
                errors.append(
                    Error(
                        code="dependency_cycle",
                        detail=f"dependency cycle {chain}",
                        where=f"{where}[{ids[cycle[0]]}] ({cycle[0]}).depends_on",
                    )
                )
    return errors
