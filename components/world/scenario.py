"""Scenario files: what happens, at which mission time.

A scenario is a list of ``[[events]]``, each with ``at_s`` (mission seconds)
and exactly one action::

    description = "..."

    [[events]]
    at_s = 0
    name = "coffee"                      # optional: lets a later event cancel it
    submit = { type = "DeliverDrink", owner = "Alice", latest_end_s = 900, priority = 10, params = { person = "Alice" } }

    [[events]]
    at_s = 400
    cancel = { name = "coffee", reason = "Alice left" }

    [[events]]
    at_s = 300
    vip = { person = "Ivan", at = "Lobby" }          # also: vip_gone = { person = "Ivan" }

    [[events]]
    at_s = 500
    block = { a = "Elevator1", b = "Corridor1" }     # also: unblock = { a, b }

    [[events]]
    at_s = 600
    lost = { object = "HotCoffee" }                  # also: seen = { person = "Bob", location = "Kitchen" }

``submit`` is a :class:`TaskRequest` (its window in mission seconds); the
world changes are those of :mod:`opportune.schemas.world`.  Events run in
time order (ties in file order).
"""

from __future__ import annotations

from pathlib import Path

import msgspec

from opportune.components.domain.files import convert, read_toml, resolve
from opportune.components.errors import InputError
from opportune.schemas.common import Error, Name, Seconds, Text
from opportune.schemas.task import TaskRequest
from opportune.schemas.world import (
    BlockPath,
    ObjectLost,
    PersonSeen,
    UnblockPath,
    VipArrives,
    VipLeaves,
    WorldChange,
)


class ScenarioError(InputError):
    pass


class CancelSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: Name
    reason: Text = ""


class PathSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    a: Name
    b: Name


class VipSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    person: Name
    at: Name = "Lobby"


class PersonSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    person: Name


class ObjectSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    object: Name
    detail: Text = ""


class SeenSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    person: Name
    location: Name


class EventSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    at_s: Seconds
    name: Name | None = None
    submit: TaskRequest | None = None
    cancel: CancelSpec | None = None
    vip: VipSpec | None = None
    vip_gone: PersonSpec | None = None
    block: PathSpec | None = None
    unblock: PathSpec | None = None
    lost: ObjectSpec | None = None
    seen: SeenSpec | None = None


class ScenarioFile(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    description: Text = ""
    events: list[EventSpec] = []


ACTIONS = ("submit", "cancel", "vip", "vip_gone", "block", "unblock", "lost", "seen")


class Submission(msgspec.Struct, frozen=True, kw_only=True):
    at_s: int
    name: str
    request: TaskRequest


class Cancellation(msgspec.Struct, frozen=True, kw_only=True):
    at_s: int
    name: str
    reason: str


class Change(msgspec.Struct, frozen=True, kw_only=True):
    at_s: int
    change: WorldChange


Event = Submission | Cancellation | Change


class Scenario(msgspec.Struct, frozen=True, kw_only=True):
    source: str
    description: str
    events: list[Event]

    @property
    def requests(self) -> int:
        return sum(isinstance(e, Submission) for e in self.events)

    @property
    def last_s(self) -> int:
        return max((e.at_s for e in self.events), default=0)


def load_scenario(path: Path) -> Scenario:
    where = str(path)
    spec = convert(read_toml(path, ScenarioError), ScenarioFile, where, ScenarioError)
    errors: list[Error] = []
    events: list[Event] = []
    names: set[str] = set()
    for k, e in enumerate(spec.events):
        place = f"{where}, events[{k}]"
        given = [a for a in ACTIONS if getattr(e, a) is not None]
        if len(given) != 1:
            errors.append(
                Error(
                    code="one_action",
                    detail=f"an event has exactly one of {', '.join(ACTIONS)}; this one has {', '.join(given) or 'none'}",
                    where=place,
                )
            )
            continue
        if e.submit is not None:
            name = e.name or f"request{k + 1}"
            if name in names:
                errors.append(
                    Error(code="duplicate_name", detail=f"event name {name!r} used twice", where=place)
                )
            names.add(name)
            events.append(Submission(at_s=e.at_s, name=name, request=e.submit))
        elif e.cancel is not None:
            if e.cancel.name not in names:
                errors.append(
                    Error(
                        code="unknown_name",
                        detail=f"cancel names {e.cancel.name!r}, which no earlier submit event has",
                        where=f"{place}.cancel.name",
                    )
                )
            events.append(Cancellation(at_s=e.at_s, name=e.cancel.name, reason=e.cancel.reason))
        else:
            events.append(Change(at_s=e.at_s, change=_change(e)))
    if errors:
        raise ScenarioError(errors)
    order = sorted(range(len(events)), key=lambda i: (events[i].at_s, i))
    return Scenario(source=where, description=spec.description, events=[events[i] for i in order])


def _change(e: EventSpec) -> WorldChange:
    t = e.at_s
    if e.vip is not None:
        return VipArrives(person=e.vip.person, at=e.vip.at, t_s=t)
    if e.vip_gone is not None:
        return VipLeaves(person=e.vip_gone.person, t_s=t)
    if e.block is not None:
        return BlockPath(a=e.block.a, b=e.block.b, t_s=t)
    if e.unblock is not None:
        return UnblockPath(a=e.unblock.a, b=e.unblock.b, t_s=t)
    if e.lost is not None:
        return ObjectLost(object=e.lost.object, detail=e.lost.detail, t_s=t)
    assert e.seen is not None
    return PersonSeen(person=e.seen.person, location=e.seen.location, t_s=t)


def find_scenario(reference: str, relative_to: Path | None = None) -> Scenario:
    """A path (``.toml``, relative to the naming file) or a built-in name in deploy/scenarios/."""
    return load_scenario(resolve(reference, "scenarios", relative_to))
