"""The look-ahead repair policy ("lookahead"): the weighed policy's alternatives,
chosen by their value over sampled futures.

Bent and Van Hentenryck's multiple-scenario approach to online routing
(consensus): the requests to come are not known, but the deployment's history
says which are likely (history.py: arrival rates by hour, type and owner).
When the weighed search (weighed.py) has more than one alternative with a plan,
this policy samples :data:`SCENARIOS` futures of the next :data:`HORIZON_S`
and, in each, values every alternative as what it keeps now (less its loss)
plus the priorities of the sampled requests its plan still leaves room for
(:func:`~.history.room_for`).  Each future votes for its best alternative; the
one with the most votes is taken (at equal votes the lesser loss, then the
weighed policy's own order).

It asks the scheduler for nothing more: the alternatives are the weighed
policy's trials, solved as they are, and the futures are valued against their
plans without a solve, so each decision keeps the same solve budget.
With no history (a deployment's first requests) it is the weighed policy.
"""

from __future__ import annotations

import dataclasses
import random
from dataclasses import dataclass, field
from typing import ClassVar

from opportune.components.domain.travel import TravelMap
from opportune.schemas.schedule import ScheduledSubtask

from .history import Future, History, room_for
from .policy import Trial
from .weighed import WeighedRepair

SCENARIOS = 8  # sampled futures a decision is weighed over
HORIZON_S = 1800  # how far ahead a future reaches


@dataclass(frozen=True)
class Outlook:
    """What the look-ahead needs of the task layer: the futures and the robot's start."""

    futures: tuple[tuple[Future, ...], ...] = ()
    travel: TravelMap | None = None
    here: str = ""
    now: int = 0


@dataclass
class LookaheadRepair(WeighedRepair):
    # A history known before the deployment's own (earlier mornings' recordings); the
    # task layer adds the tasks its pool has accepted (its journal) to it.
    history: ClassVar[History | None] = None

    outlook: Outlook = field(default_factory=Outlook)
    votes: dict[Trial, int] = field(default_factory=dict)
    _plans: dict[Trial, list[ScheduledSubtask]] = field(default_factory=dict)

    def seen_plan(self, trial: Trial, entries: list[ScheduledSubtask]) -> None:
        self._plans[trial] = entries

    def _settle(self) -> None:
        look = self.outlook
        plans = {t: self._plans.get(self._solved_as.get(t, t)) for t, _ in self._options}
        if len(self._options) < 2 or not look.futures or look.travel is None or any(p is None for p in plans.values()):
            super()._settle()
            return
        votes = {t: 0 for t, _ in self._options}
        for future in look.futures:
            value = {t: room_for(plans[t] or [], look.here, look.now, future, look.travel) - loss
                     for t, loss in self._options}  # fmt: skip
            best = max(self._options, key=lambda o: (value[o[0]], -o[1], not o[0].interrupt, -len(o[0].cancel)))
            votes[best[0]] += 1
        self.votes = votes
        chosen, loss = max(self._options,
                           key=lambda o: (votes[o[0]], -o[1], not o[0].interrupt, -len(o[0].cancel)))  # fmt: skip
        self._queue = []
        said = "; ".join(f"{label}: loses {v:g}" for label, v in self.losses_said().items())
        counted = ", ".join(f"{self.said(t)} {n}" for t, n in votes.items())
        self.chosen = dataclasses.replace(
            chosen, reason=f"{chosen.reason} (weighed: {said}; futures sampled from the history, "
                           f"{len(look.futures)} of the next {HORIZON_S // 60} min, voted: {counted})")  # fmt: skip
        self.solved = self._solved_as.get(chosen, chosen)


def sample_futures(history: History, now: int, seed: int) -> tuple[tuple[Future, ...], ...]:
    """:data:`SCENARIOS` futures of the next :data:`HORIZON_S`, the same for the same seed."""
    rng = random.Random(seed)
    return tuple(tuple(history.sample(now, HORIZON_S, rng)) for _ in range(SCENARIOS))
