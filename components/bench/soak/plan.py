"""Pure: what a soak plays, day after day, and what it does to the deployment on the way.

A soak of ``days`` days is one mission: each day's morning is a seeded random
morning (:func:`~opportune.components.bench.mornings.morning`) moved to that
day (its times plus ``day * 86 400``), its requests and cancels only (the
world's changes are in a robot's namespace, and the soak's world plays in the
fleet's, where its requests go).  On the way, ``kills_per_day`` peers are
killed with SIGKILL at random times of each morning; besides the draw, the
peers of ``sure`` (the fleet layer, by default) are each killed once, on the
second day (the only one of a one-day soak) an hour and forty minutes into
its morning: after the first day's level, after the full disk's hour, while
the fleet still holds tasks it handed on.  On one day (the middle one) the
data folder's disk is filled to the last byte for an hour of the morning,
then emptied.

The same seed gives the same soak.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass

import msgspec

from opportune.components.bench.mornings import MorningSpec, morning
from opportune.components.world.scenario import Cancellation, Event, Scenario, Submission

DAY_S = 86_400
MORNING = MorningSpec(requests=(10, 16), length_s=2 * 3600)  # a morning of requests, some hours of windows
FULL_FROM_S, FULL_FOR_S = 30 * 60, 60 * 60  # the full disk: from half an hour into the morning, an hour long
SURE_AT_S = 100 * 60  # the sure kills: into the second morning, after the full disk's hour


@dataclass(frozen=True)
class SoakKill:
    at_s: int  # mission time
    peer: str  # the launcher's label: "r1/task", "user" (the fleet), "recorder"


@dataclass(frozen=True)
class SoakPlan:
    days: int
    seed: int
    scenario: Scenario
    kills: list[SoakKill]
    full_disk: tuple[int, int] | None  # (from, until) mission time, or None

    @property
    def last_s(self) -> int:
        return max((e.at_s for e in self.scenario.events), default=0)


def _moved(e: Event, day: int) -> Event | None:
    shift = day * DAY_S
    if isinstance(e, Submission):
        r = e.request
        request = msgspec.structs.replace(
            r,
            earliest_start_s=r.earliest_start_s + shift,
            latest_end_s=r.latest_end_s + shift,
            latest_end_hard_s=r.latest_end_hard_s + shift if r.latest_end_hard_s is not None else None,
        )
        return Submission(at_s=e.at_s + shift, name=f"d{day + 1}-{e.name}", request=request)
    if isinstance(e, Cancellation):
        return Cancellation(at_s=e.at_s + shift, name=f"d{day + 1}-{e.name}", reason=e.reason)
    return None  # a world change: not played (see the module's doc)


def soak_plan(days: int, seed: int, victims: Sequence[str], kills_per_day: int = 2, full_disk: bool = True,
              sure: Sequence[str] = ("user",)) -> SoakPlan:  # fmt: skip
    """``days`` random mornings one after another, the kills among ``victims`` and the full disk.

    Every peer of ``sure`` that is among ``victims`` is killed once whatever the
    draw: a random draw of two a day among fourteen peers may spare the fleet
    layer for a week (the seven-day soak of bench/results/soak-7d-3r-before.md did)."""
    if days < 1:
        raise ValueError("a soak is at least one day")
    rng = random.Random(f"soak {seed}")
    events: list[Event] = []
    kills: list[SoakKill] = []
    for day in range(days):
        for e in morning(rng.randrange(1 << 30), MORNING).events:
            moved = _moved(e, day)
            if moved is not None:
                events.append(moved)
        for _ in range(kills_per_day if victims else 0):
            at = day * DAY_S + rng.randrange(5 * 60, MORNING.length_s)
            kills.append(SoakKill(at_s=at, peer=rng.choice(list(victims))))
    sure_day = min(1, days - 1)
    kills += [SoakKill(at_s=sure_day * DAY_S + SURE_AT_S, peer=p) for p in sure if p in victims]
    disk_day = days // 2
    window = (disk_day * DAY_S + FULL_FROM_S, disk_day * DAY_S + FULL_FROM_S + FULL_FOR_S) if full_disk else None
    scenario = Scenario(source=f"soak {seed}", description=f"{days} random mornings (seed {seed})",
                        events=sorted(events, key=lambda e: (e.at_s, not isinstance(e, Submission))))  # fmt: skip
    return SoakPlan(days=days, seed=seed, scenario=scenario, kills=sorted(kills, key=lambda k: k.at_s),
                    full_disk=window)  # fmt: skip
