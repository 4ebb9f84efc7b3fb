"""A second generator of pools, written from another idea than generate.py's.

generate.py draws tasks from the catalog on the office map and a window per
*task* around a random execution.  This one starts from the robot's day:

- a building of its own per pool (one to three floors, corridors with rooms,
  a lift, a kitchen), drawn from the seed, so the travel times are not the
  office map's;
- jobs that are not the catalog's: single visits, escorts (a subtask that
  walks from one room to another), fetch-and-drop pairs, hot drinks, and
  chains of three or four steps (fetch, prepare, deliver, report) with
  cool-downs on some of their links;
- a route walked first: the robot executes the jobs in a random order that
  keeps each chain's order (a chain, once started, is usually carried on),
  with idle time drawn from a heavy tail; the walk is timed in the
  scheduler's own units (each travel and operation rounded up to 60 s, as
  the scheduler rounds them), so it survives the discretization;
- then a window per *subtask*, drawn around its planted times from a mixture
  (tight: a few minutes either side; medium: half an hour on average; open:
  from the start of the day to its end), and each cool-down as its planted
  delay plus a random slack.

So every pool has the walked route as a known feasible schedule
(``GeneratedPool.known``).  Classes: ``day`` (mostly single visits and
escorts, some pairs and drinks) and ``chains`` (dense chains and many drinks
with cool-downs).  Never tuned against the scheduler: the parameters were
set once, from the idea, before any solve.  The same (seed, size, class)
always gives the same pool.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Literal

from opportune.components.domain.travel import TravelMap
from opportune.schemas.map import Edge, Location, Map
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

from .generate import GeneratedPool

RouteClass = Literal["day", "chains"]
UNIT_S = 60
# job kinds and how often each class draws them
_MIX: dict[str, dict[str, float]] = {
    "day": {"visit": 0.45, "escort": 0.2, "pair": 0.2, "drink": 0.1, "chain": 0.05},
    "chains": {"visit": 0.1, "escort": 0.05, "pair": 0.1, "drink": 0.35, "chain": 0.4},
}


@dataclass(frozen=True)
class _Step:
    type: str
    start: str
    end: str
    operation_s: int
    cooled: bool = False  # a cool-down binds it to the step before


def building(rng: random.Random, name: str) -> Map:
    floors = rng.randint(1, 3)
    locations = [Location(name="Dock", kind="room"), Location(name="Kitchen", kind="kitchen")]
    edges: list[Edge] = []
    for f in range(floors):
        corridor = [f"F{f}C{k}" for k in range(rng.randint(4, 8))]
        locations.append(Location(name=f"F{f}Lift", kind="elevator", floor=f))
        edges.append(Edge(a=f"F{f}Lift", b=corridor[0], travel_s=rng.randint(10, 30)))
        if f:
            edges.append(Edge(a=f"F{f - 1}Lift", b=f"F{f}Lift", travel_s=rng.randint(40, 90)))
        for k, c in enumerate(corridor):
            locations.append(Location(name=c, kind="corridor", floor=f))
            if k:
                edges.append(Edge(a=corridor[k - 1], b=c, travel_s=rng.randint(15, 60)))
            for r in range(rng.randint(1, 3)):
                room = f"F{f}R{k}{r}"
                locations.append(Location(name=room, kind="room", floor=f))
                edges.append(Edge(a=c, b=room, travel_s=rng.randint(10, 45)))
        if f == 0:
            edges.append(Edge(a="Dock", b=rng.choice(corridor), travel_s=rng.randint(10, 40)))
            edges.append(Edge(a="Kitchen", b=rng.choice(corridor), travel_s=rng.randint(10, 40)))
    return Map(name=name, locations=locations, edges=edges)


class RouteGenerator:
    def pool(self, size: int, seed: int, kind: RouteClass = "day") -> GeneratedPool:
        if kind not in _MIX:
            raise ValueError(f"route pools are of class {' or '.join(_MIX)}, not {kind!r}")
        rng = random.Random(f"routes-{kind}-{size}-{seed}")
        name = f"{kind}-{size}-{seed}"
        bmap = building(rng, f"routes-{name}")
        rooms = [loc.name for loc in bmap.locations if loc.kind == "room" and loc.name != "Dock"]
        jobs: list[list[_Step]] = []
        left = size
        while left > 0:
            job = self._job(rng, kind, rooms)[:left]
            jobs.append(job)
            left -= len(job)
        return self._walk(rng, name, bmap, jobs)

    def _job(self, rng: random.Random, kind: str, rooms: list[str]) -> list[_Step]:
        mix = _MIX[kind]
        what = rng.choices(list(mix), weights=list(mix.values()))[0]
        a, b, c = rng.sample(rooms, 3) if len(rooms) >= 3 else (rooms[0],) * 3
        if what == "visit":
            return [_Step("GoTo", a, a, rng.randint(30, 300))]
        if what == "escort":
            return [_Step("Escort", a, b, rng.randint(30, 120))]
        if what == "pair":
            return [
                _Step("Pick", a, a, rng.randint(30, 90)),
                _Step("Drop", b, b, rng.randint(30, 90), rng.random() < 0.3),
            ]
        if what == "drink":
            return [
                _Step("MakeHotDrink", "Kitchen", "Kitchen", rng.randint(120, 240)),
                _Step("DeliverDrink", a, a, rng.randint(20, 60), True),
            ]
        steps = [_Step("Fetch", a, a, rng.randint(30, 120)), _Step("Prepare", b, b, rng.randint(60, 300), rng.random() < 0.5),
                 _Step("Deliver", c, c, rng.randint(30, 90), rng.random() < 0.5)]  # fmt: skip
        if rng.random() < 0.5:
            steps.append(_Step("Report", a, a, rng.randint(20, 60), rng.random() < 0.3))
        return steps

    def _walk(self, rng: random.Random, name: str, bmap: Map, jobs: list[list[_Step]]) -> GeneratedPool:
        travel = TravelMap(bmap)

        def units(x: str, y: str) -> int:
            t = travel.d(x, y)
            if t is None:
                raise ValueError(f"{bmap.name}: no path from {x} to {y}")
            return -(-t // UNIT_S)

        nxt = [0] * len(jobs)  # the next step of each job
        planted: list[tuple[int, int, int, int]] = []  # job, step, start, end (units)
        t, here = 0, "Dock"
        current: int | None = None
        while any(nxt[j] < len(job) for j, job in enumerate(jobs)):
            open_jobs = [j for j, job in enumerate(jobs) if nxt[j] < len(job)]
            # a chain once started is usually carried on
            j = current if current is not None and current in open_jobs and rng.random() < 0.75 else rng.choice(open_jobs)
            step = jobs[j][nxt[j]]
            if rng.random() < 0.4:  # idle before setting off: a heavy tail
                t += min(120, int(rng.paretovariate(1.5)))
            start = t
            t += units(here, step.start) + units(step.start, step.end) + -(-step.operation_s // UNIT_S)
            planted.append((j, nxt[j], start, t))
            here, current = step.end, j
            nxt[j] += 1
        day_end = t + 60
        ends = {(j, k): e for j, k, _, e in planted}
        subtasks: list[Subtask] = []
        known: list[ScheduledSubtask] = []
        for j, k, s, e in planted:
            step = jobs[j][k]
            draw = rng.random()
            if draw < 0.3:  # tight: an appointment
                lead, lag = rng.randint(0, 5), rng.randint(0, 5)
            elif draw < 0.8:
                lead, lag = int(rng.expovariate(1 / 30)), int(rng.expovariate(1 / 30))
            else:  # open: any time of the day
                lead, lag = s, day_end - e
            cooldown = None
            if k and step.cooled:
                cooldown = (e - ends[(j, k - 1)] + rng.randint(0, 10)) * UNIT_S
            sub = Subtask(
                id=f"j{j}s{k}",
                task_id=f"j{j}",
                type=step.type,
                owner="routes",
                start_location=step.start,
                end_location=step.end,
                earliest_start_s=max(0, s - lead) * UNIT_S,
                latest_end_s=(e + lag) * UNIT_S,
                priority=min(10, 1 + int(rng.expovariate(0.5))),
                operation_s=step.operation_s,
                cooldown_s=cooldown,
                depends_on=f"j{j}s{k - 1}" if k else None,
            )
            subtasks.append(sub)
            known.append(
                ScheduledSubtask(subtask_id=sub.id, task_id=sub.task_id, start_s=s * UNIT_S, end_s=e * UNIT_S,
                                 start_location=sub.start_location, end_location=sub.end_location,
                                 priority=sub.priority)
            )  # fmt: skip
        # the pool lists subtasks by job, not in the planted order, so the order is not given away
        subtasks.sort(key=lambda x: (int(x.task_id[1:]), x.id))
        return GeneratedPool(
            name=name,
            map=bmap,
            state=RobotState(location="Dock", t_s=0),
            now_s=0,
            subtasks=subtasks,
            requests=[],
            known=tuple(known),
        )
