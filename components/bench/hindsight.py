"""The hindsight bound of a morning: what the robot could have done had it known
every request from the start (issue 27).

The same morning (mornings.py, or a scenario file) with every request handed
to the task layer at mission time 0, each still not to start before its
arrival (its earliest start is at least the time it arrived), the requests
their owners cancel never made, the same robot, map and catalog; played
through the same cores as every policy (play.py), solved with a generous
limit (:data:`HINDSIGHT_OPTIONS`: 10 s, 1 % gap, against the deployments' 2 s
and 5 %).  Known from the start, the requests are one pool: the failure
search (lowest priority out first, each put back in turn) chooses which of
them fit, and the scheduler orders them over the whole morning.

What it does not know in advance: the world's changes (a blocked corridor,
a stolen coffee, a person met) happen when they happen, since the scheduler
has no map that changes over time; the repair of the hindsight run meets
them as every policy does.  So the bound is a schedule the scheduler found
and the robot ran, not a proof of the optimum: a policy can beat it on a
morning (a share above 1), which says the bound is loose there.

The bound is the better of the hindsight runs under each policy given
(:func:`bound`); :func:`share` is a run's weighted share done over it.
"""

from __future__ import annotations

from dataclasses import dataclass

import msgspec

from opportune.components.world.scenario import Cancellation, Event, Scenario, Submission
from opportune.schemas.solve import SolveOptions

from .play import Measures, measure, play

HINDSIGHT_OPTIONS = SolveOptions(time_limit_s=10.0, gap=0.01)
HINDSIGHT_POLICIES = ("weighed", "slides")


def foreknown(scenario: Scenario) -> Scenario:
    """``scenario`` with every request known at 0 (none starting before its arrival)."""
    unwanted = {e.name for e in scenario.events if isinstance(e, Cancellation)}
    events: list[Event] = []
    for e in scenario.events:
        if isinstance(e, Cancellation):
            continue
        if isinstance(e, Submission):
            if e.name is not None and e.name in unwanted:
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
    done: int
    policy: str  # the policy whose hindsight run gave it
    cpu_s: float


def bound(scenario: Scenario, options: SolveOptions = HINDSIGHT_OPTIONS,
          policies: tuple[str, ...] = HINDSIGHT_POLICIES) -> Bound:  # fmt: skip
    """The hindsight bound of ``scenario``: the best of its foreknown runs."""
    known = foreknown(scenario)
    best: Bound | None = None
    for name in policies:
        played = play(known, options, policy=name)
        m = measure(played)
        cpu = sum(s.cpu_s for s in played.solves)
        if best is None or m.weighted_done > best.weighted_done:
            best = Bound(m.weighted_done, m.done, name, cpu)
    assert best is not None, "no policy to play the hindsight run with"
    return best


def share(m: Measures, b: Bound) -> float:
    """A run's priority-weighted share done, as a share of the hindsight bound's."""
    return m.weighted_done / b.weighted_done if b.weighted_done > 0 else 1.0
