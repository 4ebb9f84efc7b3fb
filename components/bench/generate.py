"""Seeded random pools drawn from the catalog and the map.

Two classes, after the experiments of the slides:

``office``  task windows of 15-120 min in a horizon of about 300 min
``wide``    task windows of 60-240 min: far fewer orders are forced

Priorities are drawn from 1-10; hot drinks keep their dependency and
cool-down.  A pool is *planted*: a random order is executed back to back
(with random idle time) and every task's window is drawn around its planted
times, so every generated pool has at least one feasible schedule, unless
``feasible=False`` asks for pools that may have none (windows drawn blind).
The same (seed, size, class) always gives the same pool.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Literal

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import Catalog, find_catalog
from opportune.components.domain.travel import TravelMap
from opportune.schemas.map import Map
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask, TaskRequest

PoolClass = Literal["office", "wide"]
WINDOWS_MIN: dict[str, tuple[int, int]] = {"office": (15, 120), "wide": (60, 240)}
HORIZON_MIN = 300
# task types and how many subtasks each yields
_TYPES = {"GoTo": 1, "DeliverMessage": 1, "AttendVIP": 1, "Escort": 2, "Transport": 2, "DeliverDrink": 2}


@dataclass(frozen=True)
class GeneratedPool:
    name: str
    map: Map
    state: RobotState
    now_s: int
    subtasks: list[Subtask]
    requests: list[tuple[str, TaskRequest]]
    # a schedule known to be feasible, when the pool's maker has one to show
    # (the other generator's planted route, a public set's best tour)
    known: tuple[ScheduledSubtask, ...] = ()


class PoolGenerator:
    def __init__(self, building: Map | None = None, catalog: Catalog | None = None) -> None:
        self.map = building or find_map("office")
        self.catalog = catalog or find_catalog()
        self.travel = TravelMap(self.map)
        self.rooms = [loc.name for loc in self.map.locations if loc.kind not in ("corridor", "elevator")]
        maker = "CoffeeMaker"
        cool = 360 - 60  # the hand-over must fit in the cool-down after the travel
        self.drink_people = [
            p for p, office in self.map.people.items() if (self.travel.d(maker, office) or 10**9) <= cool
        ]
        self.people = sorted(self.map.people)

    def pool(
        self,
        size: int,
        seed: int,
        kind: PoolClass = "office",
        feasible: bool = True,
        horizon_min: int = HORIZON_MIN,
    ) -> GeneratedPool:
        rng = random.Random(f"{kind}-{size}-{seed}")
        requests: list[tuple[str, TaskRequest]] = []
        left = size
        k = 0
        while left > 0:
            choices = [t for t, n in _TYPES.items() if n <= left]
            t = rng.choice(choices)
            k += 1
            requests.append((f"t{k}", self._request(t, rng)))
            left -= _TYPES[t]
        # decompose with a placeholder window, then plant and redraw windows
        decomposed = [
            (
                tid,
                self.catalog.decompose(
                    TaskRequest(
                        type=r.type, owner=r.owner, latest_end_s=1, priority=r.priority, params=r.params
                    ),
                    tid,
                    self.map,
                ),
            )
            for tid, r in requests
        ]
        windows = (
            self._plant(decomposed, rng, kind, horizon_min)
            if feasible
            else self._blind(decomposed, rng, kind, horizon_min)
        )
        subtasks: list[Subtask] = []
        final: list[tuple[str, TaskRequest]] = []
        for (tid, r), (w0, w1) in zip(requests, windows, strict=True):
            req = TaskRequest(
                type=r.type,
                owner=r.owner,
                earliest_start_s=w0,
                latest_end_s=w1,
                priority=r.priority,
                params=r.params,
            )
            final.append((tid, req))
            subtasks.extend(self.catalog.decompose(req, tid, self.map))
        state = RobotState(location="Home", t_s=0)
        return GeneratedPool(
            name=f"{kind}-{size}-{seed}",
            map=self.map,
            state=state,
            now_s=0,
            subtasks=subtasks,
            requests=final,
        )

    def _request(self, t: str, rng: random.Random) -> TaskRequest:
        owner = rng.choice(self.people)
        prio = rng.randint(1, 10)
        if t == "GoTo":
            params = {"room": rng.choice(self.rooms)}
        elif t == "DeliverMessage":
            params = {"person": rng.choice(self.people)}
        elif t == "AttendVIP":
            params = {
                "person": "VIP",
                "at": rng.choice(["Lobby", "Reception", "MeetingRoom1", "MeetingRoom2"]),
            }
        elif t == "Escort":
            a, b = rng.sample(self.rooms, 2)
            params = {"person": rng.choice(self.people), "from": a, "to": b}
        elif t == "Transport":
            a, b = rng.sample(self.rooms, 2)
            params = {
                "object": rng.choice(["Parcel", "Mail", "Laptop", "Book", "Toolbox"]),
                "from": a,
                "to": b,
            }
        else:
            params = {"person": rng.choice(self.drink_people)}
        return TaskRequest(type=t, owner=owner, latest_end_s=1, priority=prio, params=params)

    def _plant(
        self, tasks: list[tuple[str, list[Subtask]]], rng: random.Random, kind: str, horizon_min: int
    ) -> list[tuple[int, int]]:
        """Execute a random order and draw each window around its task's times."""
        queue = [list(subs) for _, subs in tasks]
        n = sum(len(q) for q in queue)
        mean_idle = max(0.0, (horizon_min * 60 * 0.8 - n * 360) / max(1, n))
        t, here = 0, "Home"
        span: list[list[int]] = [[-1, -1] for _ in tasks]
        while any(queue):
            k = rng.choice([i for i, q in enumerate(queue) if q])
            # a drink is delivered right after it is made: keep the cool-down
            for sub in queue[k][:2] if queue[k][0].type == "MakeHotDrink" else queue[k][:1]:
                t += int(rng.expovariate(1 / mean_idle)) // 60 * 60 if mean_idle > 0 else 0
                start = t
                t += (
                    (self.travel.d(here, sub.start_location) or 0)
                    + (self.travel.d(sub.start_location, sub.end_location) or 0)
                    + sub.operation_s
                )
                here = sub.end_location
                if span[k][0] < 0:
                    span[k][0] = start
                span[k][1] = t
                queue[k].pop(0)
        lo, hi = WINDOWS_MIN[kind]
        out = []
        for s0, s1 in span:
            length = max(rng.randint(lo, hi) * 60, s1 - s0)
            earliest = max(0, s0 - rng.randint(0, max(0, (length - (s1 - s0)) // 60)) * 60)
            out.append((earliest, max(earliest + length, s1)))
        return out

    def _blind(
        self, tasks: list[tuple[str, list[Subtask]]], rng: random.Random, kind: str, horizon_min: int
    ) -> list[tuple[int, int]]:
        lo, hi = WINDOWS_MIN[kind]
        out = []
        for _ in tasks:
            length = min(rng.randint(lo, hi), horizon_min) * 60
            earliest = rng.randint(0, max(0, horizon_min - length // 60)) * 60
            out.append((earliest, earliest + length))
        return out
