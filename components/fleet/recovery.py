"""Pure: what a restarted fleet takes back from its robots' pools.

The fleet keeps its tasks in memory; the robots keep theirs in their journals, each with the
request id it was handed with (``Task.request_id``).  A hand-off's id is the fleet's own,
``<fleet>.<fleet task id>.<moves before it>`` (:meth:`~.core.Fleet.hand_off_id`), so a pool
says which of its tasks are the fleet's, under which fleet id, and how far along its moves.

Of one fleet task seen in several pools (it moved, or a silent robot took a hand-off that then
went on to the next robot), the placement of the latest hand-off is the one the fleet follows;
between copies of the same hand-off, one not cancelled, then the one taken last (the robot that
did not answer took it first).  The robots of earlier hand-offs are those that gave it up.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from opportune.schemas.pool import PooledTask

_FLEET_ID = re.compile(r"^f(\d+)-")
# After a restart the fleet counts on this far past the highest id the pools hold: the
# requests it refused just before it stopped (no pool holds them) and the tasks on a robot
# not read yet are numbered below, and an id told once is never told again for another request.
RESTART_GAP = 1000


@dataclass(frozen=True)
class Placement:
    """One copy of a fleet task in a robot's pool."""

    robot: str
    task_id: str  # the fleet's
    moves: int  # hand-offs before this one (the ``n`` of its id)
    hand_off: str
    pooled: PooledTask


def hand_off_of(fleet: str, request_id: str | None) -> tuple[str, int] | None:
    """(the fleet's task id, moves before it) of a hand-off id of ``fleet``'s, or None."""
    prefix = f"{fleet}."
    if request_id is None or not request_id.startswith(prefix):
        return None
    task_id, _, moves = request_id[len(prefix):].rpartition(".")
    if not task_id or not moves.isdigit() or _FLEET_ID.match(task_id) is None:
        return None
    return task_id, int(moves)


def number_of(task_id: str) -> int:
    """The ``n`` of a fleet id ``f<n>-<type>`` (0 if it is none)."""
    m = _FLEET_ID.match(task_id)
    return int(m.group(1)) if m else 0


def placements(fleet: str, robot: str, pooled: list[PooledTask]) -> list[Placement]:
    """The fleet's tasks in ``robot``'s pool."""
    out = []
    for p in pooled:
        of = hand_off_of(fleet, p.task.request_id)
        if of is not None:
            out.append(Placement(robot, of[0], of[1], p.task.request_id or "", p))
    return out


def current(copies: list[Placement]) -> Placement:
    """The copy the fleet follows: of the latest hand-off, not cancelled if one is, taken last."""
    return max(copies, key=lambda c: (c.moves, c.pooled.state != "cancelled", c.pooled.task.accepted_at_s, c.robot))


def given_up_by(copies: list[Placement], now: Placement) -> list[str]:
    """The robots of earlier hand-offs, in order: they gave the task up."""
    out: list[str] = []
    for c in sorted(copies, key=lambda c: c.moves):
        if c.moves < now.moves and c.robot not in out:
            out.append(c.robot)
    return out
