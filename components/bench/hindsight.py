"""The hindsight bound of a morning: what the robot could have done had it known
every request from the start (issue 27).

The same morning (mornings.py, or a scenario file) with every request handed
to the task layer at mission time 0, each still not to start before its
arrival (its earliest start is at least the time it arrived), the requests
their owners cancel never made, the same robot, map and catalog; played
through the same cores as every policy (play.py), solved with a generous
limit (:data:`HINDSIGHT_OPTIONS`: 10 s, 1 % gap, against the deployments' 2 s
and 5 %).  Which requests to take is searched (:func:`bound`): the scheduler
plans a set over the whole morning, and a request stays in if the set with it
gets more done.

What it does not know in advance: the world's changes (a blocked corridor,
a stolen coffee, a person met) happen when they happen, since the scheduler
has no map that changes over time; the repair of the hindsight run meets
them as every policy does.  So the bound is a schedule the scheduler found
and the robot ran, not a proof of the optimum: a policy can beat it on a
morning (a share above 1), which says the bound is loose there.

:func:`share` is a run's weighted share done over the bound's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import msgspec

from opportune.components.domain.catalog import Catalog, find_catalog
from opportune.components.world.scenario import Cancellation, Event, Scenario, Submission
from opportune.schemas.solve import SolveOptions

from .play import Measures, Played, play

HINDSIGHT_OPTIONS = SolveOptions(time_limit_s=10.0, gap=0.01)
HINDSIGHT_POLICY = "weighed"  # meets the world's changes in the hindsight runs


def foreknown(scenario: Scenario, only: frozenset[str] | None = None) -> Scenario:
    """``scenario`` with every request known at 0 (none starting before its
    arrival); ``only``: the requests (by name) asked for, the others never made."""
    unwanted = {e.name for e in scenario.events if isinstance(e, Cancellation)}
    events: list[Event] = []
    for e in scenario.events:
        if isinstance(e, Cancellation):
            continue
        if isinstance(e, Submission):
            if e.name in unwanted or (only is not None and e.name not in only):
                continue  # its owner changes their mind: known, it is never asked for
            request = msgspec.structs.replace(e.request, earliest_start_s=max(e.request.earliest_start_s, e.at_s))
            events.append(msgspec.structs.replace(e, at_s=0, request=request))
        else:
            events.append(e)
    events.sort(key=lambda e: (e.at_s, not isinstance(e, Submission)))
    return msgspec.structs.replace(scenario, source=f"{scenario.source} (hindsight)", events=events)


@dataclass(frozen=True)
class Bound:
    weighted_done: float  # the best priority-weighted share done with hindsight
    done: int  # tasks done in the run that gave it (-1: a policy's own run)
    chosen: tuple[str, ...]  # the requests (by name) its run was asked for (empty: a policy's own run)
    plays: int  # the hindsight runs it took
    cpu_s: float  # their solves' process CPU time
    searched: float = 0.0  # the best of the hindsight runs alone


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
    foreknown morning through the cores (the weighed policy meets the world's
    changes), so every figure is a schedule the robot ran.

    What a policy achieved online (``achieved``: its weighted shares done) is a
    schedule knowable in hindsight too: the bound is never below the best of
    them (a foreknown replay, planned tight from the start, can lose more to
    the world's changes than the policy did)."""
    plays, cpu = 0, 0.0
    catalog = find_catalog()
    # the share is of every request of the morning (as a policy's is), whichever were asked for
    total = sum(e.request.priority or _priority(catalog, e.request.type) for e in foreknown(scenario).events
                if isinstance(e, Submission))  # fmt: skip

    def run(only: frozenset[str] | None) -> tuple[float, int, frozenset[str]]:
        nonlocal plays, cpu
        played = play(foreknown(scenario, only), options, policy=HINDSIGHT_POLICY)
        plays += 1
        cpu += sum(s.cpu_s for s in played.solves)
        final = played.final()
        done = [t for t in played.priority if final[t].state == "done"]
        return sum(played.priority[t] for t in done) / total if total else 1.0, len(done), done_names(played)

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
        return Bound(online, -1, (), plays, cpu, searched=best[0])
    return Bound(best[0], best[1], tuple(sorted(best_only)), plays, cpu, searched=best[0])


def _priority(catalog: Catalog, kind: str) -> int:
    known = catalog.types.get(kind)
    return known.priority if known is not None else 1


def share(m: Measures, b: Bound) -> float:
    """A run's priority-weighted share done, as a share of the hindsight bound's."""
    return m.weighted_done / b.weighted_done if b.weighted_done > 0 else 1.0
