"""Seeded random mornings at the office: the missions of ``opportune bench policies``.

A morning is a :class:`~opportune.components.world.scenario.Scenario`, the
same thing a scenario file holds, so one can be written out
(:func:`scenario_toml`) and played on real peers with ``opportune demo
--scenario FILE``.  It draws, from one seed:

- requests of every catalog type arriving over the morning, from several
  owners, with windows from tight (ten minutes) to loose (an hour or more),
  some starting later, priorities mostly the catalog's, some raised or
  lowered; hot drinks for anyone on the map (a few can never be served:
  their person is too far from the coffee maker);
- VIPs: a VIP appears at a location and the receptionist asks the robot to
  attend them (a long visit or a quick word), the VIP leaves later;
- blocked paths (a corridor, the elevator) opened again later, which also
  make a running subtask late (a timeout);
- a hot drink stolen (if the robot holds one then), people met on the way,
  and owners who change their mind (cancels).

Pure: the same seed gives the same morning.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass

import msgspec

from opportune.components.domain.building import find_map
from opportune.components.world.scenario import Cancellation, Change, Event, Scenario, Submission
from opportune.schemas.task import TaskRequest
from opportune.schemas.world import BlockPath, ObjectLost, PersonSeen, UnblockPath, VipArrives, VipLeaves

PEOPLE = ("Alice", "Bob", "Carol", "Dave", "Erin", "Frank", "Grace", "Heidi")
VISITORS = ("Ivan", "Judy", "Mallory", "Niaj", "Olivia", "Peggy")
OBJECTS = ("Mail", "Printout", "Package", "Keys", "Badge")
# (type, weight): what users ask for most
KINDS = (
    ("GoTo", 3),
    ("DeliverMessage", 3),
    ("Transport", 3),
    ("Escort", 2),
    ("DeliverDrink", 3),
    ("DeliverThermos", 1),
)


@dataclass(frozen=True)
class MorningSpec:
    """How big and busy a morning is."""

    requests: tuple[int, int] = (16, 25)  # drawn in this range (the VIPs' requests count too)
    length_s: int = 2 * 3600  # requests arrive over this long
    vips: tuple[int, int] = (1, 2)
    blocks: tuple[int, int] = (1, 2)
    thefts: tuple[int, int] = (0, 1)
    meetings: tuple[int, int] = (1, 3)
    cancels: tuple[int, int] = (1, 2)


MORNING = MorningSpec()
# The policies bench: shorter mornings, so that hundreds run in minutes on a shared machine.
SHORT = MorningSpec(requests=(8, 12), length_s=5400, vips=(1, 2), blocks=(0, 1), thefts=(0, 1),
                    meetings=(0, 2), cancels=(0, 1))  # fmt: skip


def morning(seed: int, spec: MorningSpec = MORNING) -> Scenario:
    """The morning of ``seed``: its events in time order."""
    rng = random.Random(seed)
    office = find_map("office")
    rooms = [loc.name for loc in office.locations if loc.kind not in ("corridor", "elevator", "dock")]
    n = rng.randint(*spec.requests)
    vips = min(n, rng.randint(*spec.vips))
    events: list[Event] = []
    names: list[tuple[int, str]] = []  # (arrival, name) of each submission

    def submit(at: int, request: TaskRequest) -> None:
        name = f"r{len(names) + 1}"
        names.append((at, name))
        events.append(Submission(at_s=at, name=name, request=request))

    for _ in range(vips):
        at = rng.randrange(0, spec.length_s)
        who, where = rng.choice(VISITORS), rng.choice(["Lobby", "Lobby", "Reception", "MeetingRoom1"])
        quick = rng.random() < 0.4
        stay = rng.randint(15, 40) * 60
        events.append(Change(at_s=at, change=VipArrives(person=who, at=where, t_s=at)))
        submit(at, TaskRequest(type="QuickVIP" if quick else "AttendVIP", owner="Heidi", earliest_start_s=at,
                               latest_end_s=at + stay, priority=10, params={"person": who, "at": where}))  # fmt: skip
        events.append(Change(at_s=at + stay, change=VipLeaves(person=who, t_s=at + stay)))
    for k in range(n - vips):
        at = rng.randrange(0, spec.length_s)
        submit(at, _request(rng, at, rooms, k))
    edges = [(e.a, e.b) for e in office.edges]
    for _ in range(rng.randint(*spec.blocks)):
        at = rng.randrange(0, spec.length_s)
        a, b = rng.choice(edges)
        back = at + rng.randint(10, 40) * 60
        events.append(Change(at_s=at, change=BlockPath(a=a, b=b, t_s=at)))
        events.append(Change(at_s=back, change=UnblockPath(a=a, b=b, t_s=back)))
    for _ in range(rng.randint(*spec.thefts)):
        at = rng.randrange(0, spec.length_s)
        events.append(
            Change(at_s=at, change=ObjectLost(object="HotCoffee", detail="someone took it", t_s=at))
        )
    for _ in range(rng.randint(*spec.meetings)):
        at = rng.randrange(0, spec.length_s)
        who, where = rng.choice(PEOPLE), rng.choice(rooms)
        events.append(Change(at_s=at, change=PersonSeen(person=who, location=where, t_s=at)))
    for _ in range(min(len(names), rng.randint(*spec.cancels))):
        arrival, name = rng.choice(names)
        at = arrival + rng.randint(2, 20) * 60
        events.append(Cancellation(at_s=at, name=name, reason="its owner changed their mind"))
    # cancels name earlier submissions: a cancel drawn twice for one name is one
    seen: set[str] = set()
    kept: list[Event] = []
    for e in sorted(events, key=lambda e: (e.at_s, not isinstance(e, Submission))):
        if isinstance(e, Cancellation):
            if e.name in seen:
                continue
            seen.add(e.name)
        kept.append(e)
    return Scenario(source=f"morning {seed}", description=f"a random morning (seed {seed})", events=kept)


def _request(rng: random.Random, at: int, rooms: list[str], k: int, kind: str | None = None,
             owner: str | None = None) -> TaskRequest:  # fmt: skip
    kind = kind or rng.choices([k for k, _ in KINDS], weights=[w for _, w in KINDS])[0]
    owner = owner or rng.choice(PEOPLE)
    start = at if rng.random() < 0.75 else at + rng.randint(5, 60) * 60
    spans = [20, 30, 45, 60, 90] if kind.startswith("Deliver") and kind != "DeliverMessage" else \
        [10, 15, 20, 30, 45, 60, 90, 120]  # fmt: skip
    span = rng.choice(spans) * 60
    priority = None if rng.random() < 0.7 else rng.randint(1, 10)
    params: dict[str, str]
    if kind == "GoTo":
        params = {"room": rng.choice(rooms)}
    elif kind == "DeliverMessage":
        params = {"person": rng.choice(PEOPLE)}
    elif kind == "Transport":
        a, b = rng.sample(rooms, 2)
        # each object its own name: the robot tells held objects apart by name
        params = {"object": f"{rng.choice(OBJECTS)}{k + 1}", "from": a, "to": b}
    elif kind == "Escort":
        a, b = rng.sample(rooms, 2)
        params = {"person": rng.choice(PEOPLE), "from": a, "to": b}
    else:
        params = {"person": rng.choice(PEOPLE)}
    return TaskRequest(type=kind, owner=owner, earliest_start_s=start, latest_end_s=start + span,
                       priority=priority, params=params)  # fmt: skip


# -- a second generator, from another idea: people with habits, and rush hours -------------
# Requests do not arrive uniformly: each person asks for a few things of their own, mostly
# at their own hours, and the whole office asks at once around the coffee break and before a
# meeting.  Made to judge the policies on mornings the first generator never made (issue 27).
RUSHES = ((0, 900, 3.0), (2700, 3600, 2.0), (5400, 6000, 2.5))  # (from, to, how much busier)


def rush_morning(seed: int, spec: MorningSpec = MORNING) -> Scenario:
    """A morning of habits and rush hours (``seed``): the same kinds of events as
    :func:`morning`, drawn from another model."""
    rng = random.Random(seed * 7919 + 17)
    office = find_map("office")
    rooms = [loc.name for loc in office.locations if loc.kind not in ("corridor", "elevator", "dock")]
    kinds = [k for k, _ in KINDS]
    habits = {p: (rng.sample(kinds, 2), rng.choice(rooms), rng.randrange(0, spec.length_s)) for p in PEOPLE}
    n = rng.randint(*spec.requests)
    events: list[Event] = []
    count = 0

    def arrival() -> int:
        while True:  # thinning: a rush is that much busier than the rest of the morning
            at = rng.randrange(0, spec.length_s)
            busier = max((w for a, b, w in RUSHES if a <= at < b), default=1.0)
            if rng.random() < busier / 3.0:
                return at

    def submit(at: int, request: TaskRequest) -> None:
        nonlocal count
        count += 1
        events.append(Submission(at_s=at, name=f"r{count}", request=request))

    for _ in range(min(n, rng.randint(*spec.vips))):  # VIPs come for the meeting
        at = rng.randrange(2400, min(spec.length_s, 4200))
        who, stay = rng.choice(VISITORS), rng.randint(10, 30) * 60
        where = rng.choice(["Lobby", "Reception"])
        events.append(Change(at_s=at, change=VipArrives(person=who, at=where, t_s=at)))
        submit(at, TaskRequest(type="AttendVIP" if rng.random() < 0.5 else "QuickVIP", owner="Heidi",
                               earliest_start_s=at, latest_end_s=at + stay, priority=10,
                               params={"person": who, "at": where}))  # fmt: skip
        events.append(Change(at_s=at + stay, change=VipLeaves(person=who, t_s=at + stay)))
    while count < n:
        owner = rng.choice(PEOPLE)
        own, room, usual = habits[owner]
        at = arrival() if rng.random() < 0.6 else min(spec.length_s - 1, max(0, int(rng.gauss(usual, 600))))
        kind = rng.choice(own) if rng.random() < 0.8 else rng.choice(kinds)
        request = _request(rng, at, rooms, count, kind=kind, owner=owner)
        if kind in ("DeliverDrink", "DeliverThermos", "DeliverMessage"):
            request = msgspec.structs.replace(request, params={"person": owner if rng.random() < 0.7
                                                               else rng.choice(PEOPLE)})  # fmt: skip
        elif kind == "GoTo":
            request = msgspec.structs.replace(request, params={"room": room})
        submit(at, request)
    for _ in range(rng.randint(*spec.blocks)):
        at = rng.randrange(0, spec.length_s)
        a, b = rng.choice([(e.a, e.b) for e in office.edges])
        back = at + rng.randint(5, 30) * 60
        events += [Change(at_s=at, change=BlockPath(a=a, b=b, t_s=at)),
                   Change(at_s=back, change=UnblockPath(a=a, b=b, t_s=back))]  # fmt: skip
    for _ in range(rng.randint(*spec.meetings)):
        at = rng.randrange(0, spec.length_s)
        events.append(Change(at_s=at, change=PersonSeen(person=rng.choice(PEOPLE), location=rng.choice(rooms),
                                                        t_s=at)))  # fmt: skip
    submitted = [e for e in events if isinstance(e, Submission)]
    for e in rng.sample(submitted, min(len(submitted), rng.randint(*spec.cancels))):
        events.append(Cancellation(at_s=e.at_s + rng.randint(2, 15) * 60, name=e.name,
                                   reason="its owner changed their mind"))  # fmt: skip
    events.sort(key=lambda e: (e.at_s, not isinstance(e, Submission)))
    return Scenario(source=f"rush morning {seed}", description=f"a morning of habits and rush hours (seed {seed})",
                    events=events)  # fmt: skip


# The mornings the policies are judged on, by name (``opportune bench policies --generator``).
GENERATORS: dict[str, Callable[[int], Scenario]] = {
    "uniform": lambda seed: morning(seed, MORNING),
    "rush": lambda seed: rush_morning(seed, MORNING),
}


def scenario_toml(scenario: Scenario) -> str:
    """The morning as a scenario file (components/world/scenario.py's format)."""
    lines = [f"description = {_q(scenario.description)}", ""]
    for e in scenario.events:
        lines += ["[[events]]", f"at_s = {e.at_s}"]
        if isinstance(e, Submission):
            r = e.request
            fields = [f"type = {_q(r.type)}", f"owner = {_q(r.owner)}", f"earliest_start_s = {r.earliest_start_s}",
                      f"latest_end_s = {r.latest_end_s}"]  # fmt: skip
            if r.priority is not None:
                fields.append(f"priority = {r.priority}")
            fields.append(
                "params = { " + ", ".join(f"{_key(k)} = {_q(v)}" for k, v in r.params.items()) + " }"
            )
            lines += [f"name = {_q(e.name)}", "submit = { " + ", ".join(fields) + " }"]
        elif isinstance(e, Cancellation):
            lines.append(f"cancel = {{ name = {_q(e.name)}, reason = {_q(e.reason)} }}")
        else:
            lines.append(_change_toml(e))
        lines.append("")
    return "\n".join(lines)


def _change_toml(e: Change) -> str:
    c = e.change
    if isinstance(c, VipArrives):
        return f"vip = {{ person = {_q(c.person)}, at = {_q(c.at)} }}"
    if isinstance(c, VipLeaves):
        return f"vip_gone = {{ person = {_q(c.person)} }}"
    if isinstance(c, BlockPath):
        return f"block = {{ a = {_q(c.a)}, b = {_q(c.b)} }}"
    if isinstance(c, UnblockPath):
        return f"unblock = {{ a = {_q(c.a)}, b = {_q(c.b)} }}"
    if isinstance(c, ObjectLost):
        return f"lost = {{ object = {_q(c.object)}, detail = {_q(c.detail)} }}"
    assert isinstance(c, PersonSeen)
    return f"seen = {{ person = {_q(c.person)}, location = {_q(c.location)} }}"


def _q(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() and k.isascii() else _q(k)
