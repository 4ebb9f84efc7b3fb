"""What the deployment's own history says of the requests to come (the look-ahead
policy's futures, lookahead.py).

Requests do not arrive at random: each person asks for their own things, at
their own hours.  :class:`History` holds the tasks a deployment has accepted
(its journal's pool, or earlier mornings' recordings), each as an
:class:`Arrival`: when it came, its type, owner and priority, how long after
its arrival its window opened and how long it stayed open, and its chain of
work (where each subtask starts and ends, its operation).  From them, arrival
rates by hour of the day, type and owner; :meth:`History.sample` draws one
likely future (Poisson arrivals at those rates, each a copy of a past
request of its hour, type and owner, moved to its new arrival).

:func:`room_for` is what a plan leaves of a future: the sampled requests,
the highest priority first, fitted into the plan's idle gaps (travel there,
the work, travel on to the next planned start), and the priorities of those
that fit.  Pure: the same history, time and seed give the same future.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from opportune.components.domain.travel import TravelMap
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.task import Task

HOUR_S = 3600
DAY_S = 24 * HOUR_S


@dataclass(frozen=True)
class Arrival:
    """One past request, as the look-ahead needs it."""

    t_s: int  # when it arrived
    type: str
    owner: str
    priority: int
    lead_s: int  # from its arrival to the opening of its window
    span_s: int  # its window's length
    chain: tuple[tuple[str, str, int], ...]  # each subtask's (start location, end location, operation s)

    @property
    def hour(self) -> int:
        return (self.t_s % DAY_S) // HOUR_S


@dataclass(frozen=True)
class Future:
    """A sampled request: where and when its work must be done."""

    arrival_s: int
    earliest_s: int
    latest_s: int
    priority: int
    chain: tuple[tuple[str, str, int], ...]


def arrival_of(task: Task) -> Arrival:
    subs = task.subtasks
    earliest = min(s.earliest_start_s for s in subs)
    latest = max(s.latest_end_s for s in subs)
    return Arrival(t_s=task.accepted_at_s, type=task.request.type, owner=task.request.owner,
                   priority=max(s.priority for s in subs), lead_s=max(0, earliest - task.accepted_at_s),
                   span_s=max(0, latest - earliest),
                   chain=tuple((s.start_location, s.end_location, s.operation_s) for s in subs))  # fmt: skip


@dataclass(frozen=True)
class History:
    """Past requests over ``days`` days (a morning counts as one)."""

    arrivals: tuple[Arrival, ...] = ()
    days: float = 1.0
    _by_hour: dict[int, list[Arrival]] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for a in self.arrivals:
            self._by_hour.setdefault(a.hour, []).append(a)

    @classmethod
    def of(cls, tasks: Iterable[Task], days: float = 1.0) -> History:
        return cls(tuple(arrival_of(t) for t in tasks), days)

    def merged(self, tasks: Iterable[Task], now: int) -> History:
        """This history and the tasks accepted today (the pool's own, up to ``now``)."""
        known = {(a.t_s, a.type, a.owner) for a in self.arrivals}
        own = [arrival_of(t) for t in tasks if (t.accepted_at_s, t.request.type, t.request.owner) not in known]
        if not own:
            return self
        # today counts as one day more (its hours to come seen by the history alone)
        return History(self.arrivals + tuple(own), self.days + 1 if self.arrivals else 1.0)

    def rate(self, hour: int) -> dict[tuple[str, str], float]:
        """Requests per hour at ``hour`` of the day, by (type, owner)."""
        counts: dict[tuple[str, str], int] = {}
        for a in self._by_hour.get(hour, []):
            counts[(a.type, a.owner)] = counts.get((a.type, a.owner), 0) + 1
        return {k: n / self.days for k, n in counts.items()}

    def sample(self, now: int, horizon_s: int, rng: random.Random) -> list[Future]:
        """One likely future: the requests arriving in ``(now, now + horizon_s]``."""
        out: list[Future] = []
        t = now
        while t < now + horizon_s:
            hour_end = min(now + horizon_s, (t // HOUR_S + 1) * HOUR_S)
            share = (hour_end - t) / HOUR_S
            pool = self._by_hour.get((t % DAY_S) // HOUR_S, [])
            for (kind, owner), per_hour in sorted(self.rate((t % DAY_S) // HOUR_S).items()):
                for _ in range(_poisson(rng, per_hour * share)):
                    like = [a for a in pool if a.type == kind and a.owner == owner]
                    a = rng.choice(like)
                    at = rng.randint(t + 1, max(t + 1, hour_end))
                    out.append(Future(arrival_s=at, earliest_s=at + a.lead_s, latest_s=at + a.lead_s + a.span_s,
                                      priority=a.priority, chain=a.chain))  # fmt: skip
            t = hour_end
        return out


def _poisson(rng: random.Random, mean: float) -> int:
    if mean <= 0:
        return 0
    limit, k, p = math.exp(-mean), 0, rng.random()
    while p > limit:
        k += 1
        p *= rng.random()
    return k


def room_for(plan: Sequence[ScheduledSubtask], here: str, now: int, future: Sequence[Future],
             travel: TravelMap) -> float:  # fmt: skip
    """The priorities of the sampled requests a plan leaves room for (each fitted
    whole into an idle gap between planned subtasks, the highest priority first)."""
    gaps: list[tuple[int, str, float, str | None]] = []  # (free from, at, free until, next start)
    t, at = now, here
    for e in sorted(plan, key=lambda e: e.start_s):
        gaps.append((t, at, e.start_s, e.start_location))
        t, at = max(t, e.end_s), e.end_location
    gaps.append((t, at, math.inf, None))
    value = 0.0
    for f in sorted(future, key=lambda f: (-f.priority, f.latest_s)):
        for k, (free, where, until, nxt) in enumerate(gaps):
            end = _fit(f, free, where, travel)
            if end is None:
                continue
            finish, last = end
            back = travel.d(last, nxt) if nxt is not None else 0
            if back is None or finish + back > until:
                continue
            gaps[k] = (finish, last, until, nxt)
            value += f.priority
            break
    return value


def _fit(f: Future, free: int, where: str, travel: TravelMap) -> tuple[int, str] | None:
    """When and where the robot, free at ``free`` at ``where``, would end ``f``'s work (None: not in its window)."""
    t, at = max(free, f.arrival_s), where
    for k, (start, end, operation) in enumerate(f.chain):
        go = travel.d(at, start)
        inner = travel.d(start, end)
        if go is None or inner is None:
            return None
        t = max(t + go, f.earliest_s) if k == 0 else t + go
        t += operation + inner
        at = end
    return (t, at) if t <= f.latest_s else None
