"""The task catalog: task types and their decomposition into subtasks.

A catalog file (``deploy/catalog.toml``) maps each type name to a
:class:`TaskType`.  :meth:`Catalog.decompose` turns a
:class:`~opportune.schemas.task.TaskRequest` into subtasks, checking every
parameter against the type and the map.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

import msgspec

from opportune.components.errors import CatalogError
from opportune.schemas.common import Error, LateCost, Name, PositiveSeconds, Priority
from opportune.schemas.map import Map
from opportune.schemas.task import Subtask, TaskRequest

from .files import convert, is_path, read_toml, resolve
from .subtasks import service_window_errors

ParamKind = Literal["location", "person", "object"]
_FIELD = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)(\.office)?\}")


class SubtaskTemplate(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: Name
    type: Name
    start: str
    end: str
    operation_s: PositiveSeconds
    person: str | None = None
    object: str | None = None
    depends_on: Name | None = None
    cooldown_s: PositiveSeconds | None = None
    opportunities: list[str] = []
    failures: list[str] = []
    # The subtask a request's service window applies to (the person is met or served
    # there); when no subtask of a type says so, its last one.
    serves: bool = False


class TaskType(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A task type.  ``late_cost_per_min`` makes its windows soft (opt-in): its
    tasks may end late at that cost per minute and unit of priority, at most
    ``max_late_s`` past the latest end when that is given.  A request may set
    or override both (``TaskRequest.late_cost_per_min``, ``latest_end_hard_s``)."""

    description: str
    priority: Priority
    late_cost_per_min: LateCost | None = None
    max_late_s: PositiveSeconds | None = None
    params: dict[Name, ParamKind] = {}
    defaults: dict[Name, str] = {}
    opportunities: list[str] = []
    failures: list[str] = []
    subtasks: list[SubtaskTemplate]


class Catalog:
    def __init__(self, types: dict[str, TaskType], source: str = "catalog") -> None:
        self.types = types
        self.source = source
        self._check()

    def _check(self) -> None:
        errors: list[Error] = []
        for tname, t in self.types.items():
            where = f"{self.source}, {tname}"
            names: set[str] = set()
            for k, sub in enumerate(t.subtasks):
                if sub.depends_on is not None and sub.depends_on not in names:
                    errors.append(
                        Error(
                            code="unknown_dependency",
                            detail=f"subtask {sub.name!r} depends on {sub.depends_on!r}, which is not an earlier subtask",
                            where=f"{where}.subtasks[{k}]",
                        )
                    )
                if sub.cooldown_s is not None and sub.depends_on is None:
                    errors.append(
                        Error(
                            code="cooldown_without_dependency",
                            detail=f"subtask {sub.name!r} has a cool-down but depends on nothing",
                            where=f"{where}.subtasks[{k}]",
                        )
                    )
                names.add(sub.name)
                if sub.serves and any(other.serves for other in t.subtasks[:k]):
                    errors.append(
                        Error(
                            code="mismatch",
                            detail=f"subtask {sub.name!r} serves, and so does an earlier one: a request's "
                            "service window applies to one subtask",
                            where=f"{where}.subtasks[{k}].serves",
                        )
                    )
                for text in _template_fields(sub):
                    for m in _FIELD.finditer(text):
                        if m.group(1) not in t.params:
                            errors.append(
                                Error(
                                    code="unknown_parameter",
                                    detail=f"template {text!r} uses undeclared parameter {m.group(1)!r}",
                                    where=f"{where}.subtasks[{k}]",
                                )
                            )
            for p in t.defaults:
                if p not in t.params:
                    errors.append(
                        Error(
                            code="unknown_parameter",
                            detail=f"default for undeclared parameter {p!r}",
                            where=f"{where}.defaults",
                        )
                    )
        if errors:
            raise CatalogError(errors)

    def decompose(
        self, request: TaskRequest, task_id: str, building: Map, where: str = "request"
    ) -> list[Subtask]:
        """The subtasks of ``request``; raises :class:`CatalogError` naming the fault."""
        t = self.types.get(request.type)
        if t is None:
            known = ", ".join(sorted(self.types))
            raise CatalogError(
                Error(
                    code="unknown_task_type",
                    detail=f"unknown task type {request.type!r} (known: {known})",
                    where=f"{where}.type",
                )
            )
        values = _bind(t, request, building, where)
        window_errors = []
        if request.latest_end_s <= request.earliest_start_s:
            window_errors.append(
                Error(
                    code="reversed_window",
                    detail=f"latest end {request.latest_end_s} s is not after earliest start {request.earliest_start_s} s",
                    where=f"{where}.latest_end_s",
                )
            )
        if request.latest_end_hard_s is not None and request.latest_end_hard_s < request.latest_end_s:
            window_errors.append(
                Error(
                    code="hard_end_before_latest_end",
                    detail=f"hard latest end {request.latest_end_hard_s} s is before the latest end {request.latest_end_s} s",
                    where=f"{where}.latest_end_hard_s",
                )
            )
        if request.latest_end_hard_s is not None and not (request.late_cost_per_min or t.late_cost_per_min):
            window_errors.append(
                Error(
                    code="hard_end_without_soft_window",
                    detail="a hard latest end needs a soft window: set late_cost_per_min (or use a type that has one)",
                    where=f"{where}.latest_end_hard_s",
                )
            )
        window_errors.extend(service_window_errors(request, where))
        if window_errors:
            raise CatalogError(window_errors)
        priority = request.priority if request.priority is not None else t.priority
        late_cost = request.late_cost_per_min or t.late_cost_per_min
        hard_end = request.latest_end_hard_s
        if late_cost and hard_end is None and t.max_late_s is not None:
            hard_end = request.latest_end_s + t.max_late_s
        if not late_cost:
            hard_end = None
        out: list[Subtask] = []
        serving = serving_subtask(t)
        for sub in t.subtasks:
            served = sub is serving

            def fill(text: str) -> str:
                return _fill(text, values, building)

            out.append(
                Subtask(
                    id=f"{task_id}.{sub.name}",
                    task_id=task_id,
                    type=sub.type,
                    owner=request.owner,
                    start_location=fill(sub.start),
                    end_location=fill(sub.end),
                    earliest_start_s=request.earliest_start_s,
                    latest_end_s=request.latest_end_s,
                    priority=priority,
                    operation_s=sub.operation_s,
                    person=fill(sub.person) if sub.person else None,
                    object=fill(sub.object) if sub.object else None,
                    cooldown_s=sub.cooldown_s,
                    depends_on=f"{task_id}.{sub.depends_on}" if sub.depends_on else None,
                    opportunities=_unique([fill(x) for x in [*t.opportunities, *sub.opportunities]]),
                    failures=_unique([fill(x) for x in [*t.failures, *sub.failures]]),
                    late_cost_per_min=late_cost,
                    latest_end_hard_s=hard_end,
                    earliest_service_s=request.earliest_service_s if served else None,
                    latest_service_s=request.latest_service_s if served else None,
                )
            )
        return out


def serving_subtask(t: TaskType) -> SubtaskTemplate | None:
    """The subtask of ``t`` that a request's service window applies to: the one marked
    ``serves``, else the last (the hand-over, the drop: where the person is served)."""
    return next((sub for sub in t.subtasks if sub.serves), t.subtasks[-1] if t.subtasks else None)


def _bind(t: TaskType, request: TaskRequest, building: Map, where: str) -> dict[str, str]:
    errors: list[Error] = []
    values: dict[str, str] = {}
    for p in request.params:
        if p not in t.params:
            errors.append(
                Error(
                    code="unknown_parameter",
                    detail=f"{request.type} takes no parameter {p!r} (it takes: {', '.join(t.params) or 'none'})",
                    where=f"{where}.params.{p}",
                )
            )
    for p in t.params:
        if p not in request.params and p not in t.defaults:
            errors.append(
                Error(
                    code="missing_parameter",
                    detail=f"{request.type} needs parameter {p!r} ({t.params[p]})",
                    where=f"{where}.params",
                )
            )
    if errors:
        raise CatalogError(errors)
    # explicit values first, then defaults (which may refer to explicit ones)
    values.update(request.params)
    for p, default in t.defaults.items():
        if p not in values:
            values[p] = _fill(default, values, building, where=f"{where}.params.{p}")
    known = {loc.name for loc in building.locations}
    for p, kind in t.params.items():
        if kind == "location" and values[p] not in known:
            errors.append(
                Error(
                    code="unknown_location",
                    detail=f"unknown location {values[p]!r} for parameter {p!r}",
                    where=f"{where}.params.{p}",
                )
            )
    if errors:
        raise CatalogError(errors)
    return values


def _fill(text: str, values: dict[str, str], building: Map, where: str = "") -> str:
    def one(m: re.Match[str]) -> str:
        value = values[m.group(1)]
        if m.group(2):  # {person.office}
            office = building.people.get(value)
            if office is None:
                # the place is the parameter left to its default; say which given value it came from, and the way out
                param = where.rpartition(".")[2] if where else ""
                given = f" (parameter {m.group(1)!r})"
                way_out = f": {param!r} defaults to {text}, give it" if param else ""
                raise CatalogError(
                    Error(
                        code="unknown_person",
                        detail=f"{value!r}{given} has no known office in map {building.name}{way_out}",
                        where=where or "params",
                    )
                )
            return office
        return value

    return _FIELD.sub(one, text)


def _template_fields(sub: SubtaskTemplate) -> list[str]:
    return [x for x in (sub.start, sub.end, sub.person, sub.object, *sub.opportunities, *sub.failures) if x]


def _unique(items: list[str]) -> list[str]:
    return list(dict.fromkeys(items))


def load_catalog(path: Path) -> Catalog:
    data = read_toml(path, CatalogError)
    types = convert(data, dict[str, TaskType], str(path), CatalogError)
    return Catalog(types, source=str(path))


def find_catalog(reference: str = "default", relative_to: Path | None = None) -> Catalog:
    if reference == "default":
        reference = "catalog"
    if is_path(reference):
        return load_catalog(resolve(reference, "", relative_to))
    from .files import builtin

    return load_catalog(builtin(f"{reference}.toml"))
