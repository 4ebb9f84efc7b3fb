"""The user layer's pure core: validate a request, name the task, and turn the
task layer's pool into the statuses users see.

A submission is checked against the catalog (type, parameters, people) and
the map (locations) with :meth:`Catalog.decompose` and :func:`check_subtasks`,
its window must not be over already, and the task must be possible on the map
at all (:func:`chain_errors`: the slides' checks before solving, applied to
the whole chain of the task's subtasks).  Every fault comes back as an
:class:`Error` that says what and where; nothing is half-accepted.

Statuses are published when they change: ``accepted`` once the task layer
holds the task, ``scheduled`` with the expected start and end (again whenever
those move), ``running``, ``done``, ``cancelled`` with why; ``rejected`` with
the request whole and every fault, the request kept in the history too (no
pool holds it: :mod:`.history`).
"""

from __future__ import annotations

import re
from typing import Any

import msgspec

from opportune.components.domain.catalog import Catalog
from opportune.components.domain.subtasks import check_subtasks
from opportune.components.domain.travel import TravelMap
from opportune.components.errors import InputError
from opportune.components.runtime.clock import format_mission
from opportune.components.task.lateness import minutes_late
from opportune.schemas.common import Error
from opportune.schemas.map import Map
from opportune.schemas.pool import TaskPool
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import Subtask, Task, TaskRequest

from .history import Rejections
from .once import Once

_NUMBERED = re.compile(r"^t(\d+)-")


class Faults(list[Error]):
    """Every fault of a request that is not a task: what a check returns instead
    of the task (``Task | Faults``; test it with ``isinstance(x, Faults)``).
    It is the list of the errors, so it goes wherever errors are listed. (Not
    ``schemas.records.Refused``: that is a payload that did not decode.)"""


def checked_task(catalog: Catalog, building: Map, request: TaskRequest, task_id: str, now: int) -> Task | Faults:
    """The request as a task named ``task_id``, or every fault it has: the
    catalog (type, parameters, people), the map (locations), a window already
    over.  The one check of a submission, wherever it arrives (a robot's user
    layer, the fleet's)."""
    try:
        subtasks = catalog.decompose(request, task_id, building, where="request")
    except InputError as exc:
        return Faults(exc.errors)
    errors = check_subtasks(subtasks, building, where="request.subtasks")
    if request.latest_end_s <= now:
        errors.append(
            Error(
                code="window_over",
                detail=f"latest end {request.latest_end_s} s is not after now ({now} s mission time)",
                where="request.latest_end_s",
            )
        )
    elif not errors:
        errors = chain_errors(subtasks, building, now)
    if errors:
        return Faults(errors)
    return Task(id=task_id, request=request, subtasks=subtasks, accepted_at_s=now)


def chain_errors(subtasks: list[Subtask], building: Map, now: int) -> list[Error]:
    """What makes the task impossible wherever the robot is and whatever else it
    does: the slides' checks before solving (``c_i >= o_i + d(l^s_i, l^e_i)``,
    ``w_min_i + o_i + d(l^s_i, l^e_i) <= w_max_i``) applied to the chain of each
    subtask from the one it depends on (the pick-up, the make step), on the
    map with no path blocked.

    - a cool-down must hold the travel from the end of the subtask depended on
      to the dependant's start, its operation and its own travel (a coffee
      that cannot reach its person from the coffee maker before it cools);
    - the window, from ``max(earliest start, now)``, must hold the whole chain
      up to each subtask: every operation and the travel between them.

    A blocked path or a busy robot may still keep a task that passes from
    being done (the scheduler and the repair decide then); one that fails can
    never be, so it is refused at once."""
    try:
        travel = TravelMap(building)
    except InputError as exc:
        return exc.errors
    by_id = {s.id: s for s in subtasks}
    place = {s.id: f"request.subtasks[{k}] ({s.id})" for k, s in enumerate(subtasks)}
    errors: list[Error] = []
    chain_s: dict[str, int] = {}  # subtask -> least time from the chain's first start to its end
    for s in subtasks:  # the catalog lists a subtask after the one it depends on
        inner = travel.d(s.start_location, s.end_location)
        dep = by_id.get(s.depends_on) if s.depends_on else None
        hop = travel.d(dep.end_location, s.start_location) if dep is not None else 0
        if inner is None or hop is None:
            a, b = (s.start_location, s.end_location) if inner is None else (dep.end_location, s.start_location)  # type: ignore[union-attr]
            errors.append(Error(code="unreachable", detail=f"no path from {a} to {b} on map {building.name}",
                                where=place[s.id]))  # fmt: skip
            continue
        own = hop + s.operation_s + inner
        chain_s[s.id] = own + (chain_s.get(dep.id, 0) if dep is not None else 0)
        if dep is not None and s.cooldown_s is not None and own > s.cooldown_s:
            errors.append(
                Error(
                    code="cooldown_too_short",
                    detail=(
                        f"{s.id} must end within {s.cooldown_s} s of {dep.id}'s end, but needs "
                        f"travel {dep.end_location} -> {s.start_location} {hop} s + operation "
                        f"{s.operation_s} s + travel {s.start_location} -> {s.end_location} {inner} s = {own} s"
                    ),
                    where=f"{place[s.id]}.cooldown_s",
                )
            )
        first = max(s.earliest_start_s, now)
        if first + chain_s[s.id] > s.latest_end_s:
            errors.append(
                Error(
                    code="window_too_small",
                    detail=(
                        f"{s.id} ends at mission {format_mission(s.latest_end_s)} at the latest, but its "
                        f"chain needs {chain_s[s.id]} s from mission {format_mission(first)} (the earliest "
                        f"start or now): mission {format_mission(first + chain_s[s.id])}"
                    ),
                    where=f"{place[s.id]}.latest_end_s",
                )
            )
    return errors


def reason_of(errors: list[Error]) -> str:
    """A refusal said in a line: each fault's place and what is wrong there."""
    return "; ".join(f"{e.where}: {e.detail}" if e.where else e.detail for e in errors)


class UserLayer:
    def __init__(self, catalog: Catalog, building: Map) -> None:
        self.catalog = catalog
        self.map = building
        self.count = 0
        self.published: dict[str, TaskStatus] = {}
        self.history = Rejections()  # the requests refused, whole: no pool holds them
        self.once: Once[Any] = Once()  # each request id's first answer (once.py)

    def new_task(self, request: TaskRequest, now: int, request_id: str | None = None,
                 client: str | None = None, client_request_id: str | None = None) -> tuple[str, Task | Faults]:  # fmt: skip
        """A new task id, and the task to hand down or every fault of the request.

        A rejected request has an id too, so that its status (rejected, and why)
        can be published like any other.  The task carries the submit's request id and
        client: the task layer's journal keeps them (a retry after a restart finds the task,
        the quotas count it)."""
        self.count += 1
        task_id = f"t{self.count}-{request.type}"
        task = checked_task(self.catalog, self.map, request, task_id, now)
        if isinstance(task, Task) and (request_id is not None or client is not None or client_request_id is not None):
            task = msgspec.structs.replace(task, request_id=request_id, client=client,
                                           client_request_id=client_request_id)  # fmt: skip
        return task_id, task

    def accepted(self, task_id: str, now: int) -> list[TaskStatus]:
        """The task layer confirmed the task: its first status (unless the pool told us first)."""
        if task_id in self.published:
            return []
        return self._changed([TaskStatus(task_id=task_id, state="accepted", t_s=now)])

    def rejected(self, task_id: str, errors: list[Error], now: int, request: TaskRequest) -> list[TaskStatus]:
        """A request refused (by the checks here, or by the task layer): its status, with the
        request whole and every fault, and kept in the history (:mod:`.history`)."""
        self.history.keep(task_id, request, errors, now)
        status = TaskStatus(task_id=task_id, state="rejected", t_s=now, reason=reason_of(errors),
                            request=request, errors=list(errors))  # fmt: skip
        return self._changed([status])

    def on_pool(self, pool: TaskPool) -> list[TaskStatus]:
        """Statuses that changed in the task layer's pool."""
        statuses = []
        for p in pool.tasks:
            m = _NUMBERED.match(p.task.id)
            if m:  # after a restart, new ids continue after the pool's
                self.count = max(self.count, int(m.group(1)))
            if p.task.request_id is not None:  # after a restart, a retry of its id gets its answer
                self.once.held(p.task.request_id, p.task.request, p.task.id)
            open_ = p.state in ("scheduled", "running")
            late = p.expected_late_s if open_ else 0
            reason = p.reason
            if late:  # a soft window passed: its owner is told how late
                reason = f"{reason}; expected {minutes_late(late)} min late" if reason else f"expected {minutes_late(late)} min late"
            statuses.append(
                TaskStatus(
                    task_id=p.task.id,
                    state=p.state,
                    t_s=p.since_s,
                    expected_start_s=p.expected_start_s if open_ else None,
                    expected_end_s=p.expected_end_s if p.state != "accepted" else None,
                    expected_late_s=late,
                    reason=reason,
                )
            )
        return self._changed(statuses)

    def _changed(self, statuses: list[TaskStatus]) -> list[TaskStatus]:
        out = []
        for s in statuses:
            before = self.published.get(s.task_id)
            if before is not None and _same(before, s):
                continue
            if s.state in ("running", "done") and (before is None or before.state == "accepted"):
                # The task layer scheduled and started it in one step (the pool
                # only shows the latest state): users still see it scheduled first.
                scheduled = msgspec.structs.replace(s, state="scheduled", reason="")
                out.append(scheduled)
            self.published[s.task_id] = s
            out.append(s)
        return out


def _same(a: TaskStatus, b: TaskStatus) -> bool:
    return (a.state, a.expected_start_s, a.expected_end_s, a.expected_late_s, a.reason) == (
        b.state,
        b.expected_start_s,
        b.expected_end_s,
        b.expected_late_s,
        b.reason,
    )
