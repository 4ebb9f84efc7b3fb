"""The hindsight bound of a morning: what the robot could have done had it known
the whole morning from the start (issue 27).

The same morning (mornings.py, or a scenario file) played as the world a
planner knowing it all could have made the most of:

- every request handed to the task layer at mission time 0, each still not to
  start before its arrival (its earliest start is at least the time it
  arrived), the requests their owners cancel never made;
- the world's hindrances taken at their best for the robot: a blocked path
  is open all morning and a hot drink is never stolen.  The scheduler has no
  map that changes over time, so a path blocked from 10:05 to 10:40 cannot be
  planned around as such; lifting it is a relaxation: whatever a foreknowing
  robot could have done in the real morning (routing around the block, waiting
  for it, keeping no coffee in hand at the theft), it can do here too, as
  travel only gets shorter and nothing is lost.  So the bound is an upper
  limit of what any repair could reach, not a schedule of the real morning;
- a person met somewhere else is not met: each stays where the map says all
  morning.  Met, a person moves every pending subtask that serves them (the
  task layer's specific repair), which can leave a plan made from 0 with no
  room for tasks that, online, arrived only after the meeting and were never
  moved; what the bound gives up is the shorter trip a policy may find by
  going where the person was met (where that wins, the policy's run is the
  bound, below);
- a VIP arrives and leaves at their own times, as they did (their requests'
  windows are those times already);

the same robot, map and catalog; played through the same cores as every
policy (play.py), solved with a generous limit (:data:`HINDSIGHT_OPTIONS`:
10 s, 1 % gap, against the deployments' 2 s and 5 %).  Which requests to take
is searched (:func:`bound`): the scheduler plans a set over the whole morning,
and a request stays in if the set with it gets more done.

What it still does not reach: the search is greedy and each solve stops at
its limit or gap, so a better set or order may exist (the bound is not a
proof of the optimum); a delivery done where its person was met is not
among its schedules.
Where a policy's own run does better than every hindsight run (it should
not: its set of done requests is a starting point), that run is the bound
and :attr:`Bound.done` says so.

:func:`share` is a run's weighted share done over the bound's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import msgspec

from opportune.components.domain.catalog import Catalog, find_catalog
from opportune.components.world.scenario import Cancellation, Change, Event, Scenario, Submission
from opportune.schemas.solve import SolveOptions
from opportune.schemas.world import BlockPath, ObjectLost, PersonSeen, UnblockPath

from .play import Measures, Played, play

HINDSIGHT_OPTIONS = SolveOptions(time_limit_s=10.0, gap=0.01)
HINDSIGHT_POLICY = "weighed"  # meets what still happens in the hindsight runs (a VIP, a person met)
# The world's changes a planner knowing the morning is spared (see the module's docstring).
HINDRANCES = (BlockPath, UnblockPath, ObjectLost, PersonSeen)


def foreknown(scenario: Scenario, only: frozenset[str] | None = None) -> Scenario:
    """``scenario`` with every request known at 0 (none starting before its
    arrival) and no hindrance (a blocked path, a theft, a person met
    elsewhere); ``only``: the requests (by name) asked for, the others never made.

    A request its owner cancels is known with its window ending at the cancel:
    done before, it counts (as a policy's run counts it), after, it is moot."""
    cancels = {e.name: e.at_s for e in scenario.events if isinstance(e, Cancellation)}
    events: list[Event] = []
    for e in scenario.events:
        if isinstance(e, Cancellation):
            continue
        if isinstance(e, Change) and isinstance(e.change, HINDRANCES):
            continue  # known in advance, planned around: lifted (a relaxation, an upper limit)
        if isinstance(e, Submission):
            if only is not None and e.name not in only:
                continue
            start = max(e.request.earliest_start_s, e.at_s)
            end = min(e.request.latest_end_s, cancels.get(e.name, e.request.latest_end_s))
            if end <= start:
                continue  # cancelled before it could start: never worth asking for
            request = msgspec.structs.replace(e.request, earliest_start_s=start, latest_end_s=end)
            events.append(msgspec.structs.replace(e, at_s=0, request=request))
        else:
            events.append(e)
    events.sort(key=lambda e: (e.at_s, not isinstance(e, Submission)))
    return msgspec.structs.replace(scenario, source=f"{scenario.source} (hindsight)", events=events)


def flattened(scenario: Scenario) -> Scenario:
    """``scenario`` with every request of priority 1: its bound's weighted share is
    the share of tasks done (the bound searched for the count, not the priorities)."""
    events = [msgspec.structs.replace(e, request=msgspec.structs.replace(e.request, priority=1))
              if isinstance(e, Submission) else e for e in scenario.events]  # fmt: skip
    return msgspec.structs.replace(scenario, source=f"{scenario.source} (every priority 1)", events=events)


@dataclass(frozen=True)
class Bound:
    weighted_done: float  # the best priority-weighted share done with hindsight
    done: int  # tasks done in the run that gave it (-1: a policy's own run)
    chosen: tuple[str, ...]  # the requests (by name) its run was asked for (empty: a policy's own run)
    plays: int  # the hindsight runs it took
    cpu_s: float  # their solves' process CPU time
    searched: float = 0.0  # the best of the hindsight runs alone
    requests: int = 0  # the morning's requests (refused ones too, not those their owners cancel)

    @property
    def share_done(self) -> float | None:
        """Tasks done over the requests in the run that gave the bound (None: a policy's own run)."""
        return self.done / self.requests if self.done >= 0 and self.requests else None


def done_names(p: Played) -> frozenset[str]:
    """The requests (by name) a run got done: a set known to be possible."""
    final = p.final()
    return frozenset(name for name, tid in p.names.items() if final[tid].state == "done")


def bound(scenario: Scenario, options: SolveOptions = HINDSIGHT_OPTIONS,
          done_online: Sequence[frozenset[str]] = (), achieved: Sequence[float] = ()) -> Bound:  # fmt: skip
    """The hindsight bound of ``scenario``.

    Known from the start, which requests to take is the question: the run
    asked for all of them (its failure search chooses, the lowest priority
    out first), and each set of requests a policy got done online (``done_online``:
    possible, as it was done) are the starting points; from the best, every
    other request is tried in, the highest priority first, and stays if the
    morning's weighted share done grows.  Each try is a whole run of the
    foreknown morning through the cores (its hindrances lifted), so every
    figure is a schedule the robot ran in that morning.

    What a policy achieved online (``achieved``: its weighted shares done) is a
    schedule the foreknown morning allows too (its set was done with the
    hindrances): should the search end below it (a solve stopped at its
    limit), the bound is that run, never below it."""
    plays, cpu = 0, 0.0
    catalog = find_catalog()
    # The share is of every request of the morning (as a policy's is), whichever were asked
    # for; one its owner cancels counts only if done before the cancel (as in a policy's run).
    cancelled = {e.name for e in scenario.events if isinstance(e, Cancellation)}
    submitted = [e for e in scenario.events if isinstance(e, Submission)]
    worth = {e.name: e.request.priority or _priority(catalog, e.request.type) for e in submitted}
    total = sum(p for name, p in worth.items() if name not in cancelled)
    requests = sum(name not in cancelled for name in worth)

    def run(only: frozenset[str] | None) -> tuple[float, int, frozenset[str], int]:
        nonlocal plays, cpu
        played = play(foreknown(scenario, only), options, policy=HINDSIGHT_POLICY)
        plays += 1
        cpu += sum(s.cpu_s for s in played.solves)
        names = done_names(played)
        late_mind = [n for n in names if n in cancelled]  # done before their owners' cancels
        whole = total + sum(worth[n] for n in late_mind)
        got = sum(worth[n] for n in names)
        return got / whole if whole else 1.0, len(names), names, requests + len(late_mind)

    best = run(None)
    best_only = best[2]
    for start in {s for s in done_online if s}:
        tried = run(start)
        if tried[0] > best[0]:
            best, best_only = tried, start
    asked = [e for e in foreknown(scenario).events if isinstance(e, Submission) and e.name not in best_only]
    asked.sort(key=lambda e: -(e.request.priority or _priority(catalog, e.request.type)))
    for e in asked:
        only = best_only | {e.name}
        tried = run(only)
        if tried[0] > best[0] + 1e-9:
            best, best_only = tried, only
    online = max(achieved, default=0.0)
    if online > best[0]:
        return Bound(online, -1, (), plays, cpu, searched=best[0], requests=best[3])
    return Bound(best[0], best[1], tuple(sorted(best_only)), plays, cpu, searched=best[0], requests=best[3])


def _priority(catalog: Catalog, kind: str) -> int:
    known = catalog.types.get(kind)
    return known.priority if known is not None else 1


def share(m: Measures, b: Bound) -> float:
    """A run's priority-weighted share done, as a share of the hindsight bound's."""
    return m.weighted_done / b.weighted_done if b.weighted_done > 0 else 1.0
