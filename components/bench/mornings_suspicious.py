"""Decisions that bought nothing, found in a played morning (play.py).

Two kinds, the two a reader of a recording notices (issue 27):

- **room for nothing**: the policy interrupted a task to make room for
  another (the tasks the plan of that moment held for the first time), and
  that task was then cancelled by the policy within :data:`ROOM_S`, before it
  ever started: the work
  thrown away by the interruption bought nothing;
- **interrupted, then cancelled**: a task the policy interrupted is cancelled
  by the policy within :data:`SOON_S` of the interruption ("putting it back
  left no plan"): the interruption only delayed the cancellation.

An owner's cancel is never counted: the policy did not choose it.
"""

from __future__ import annotations

from dataclasses import dataclass

from .play import Played

SOON_S = 60  # an interrupted task cancelled this soon after: the interruption only delayed it
# the task an interruption made room for, cancelled this soon after it without having started:
# the interruption bought nothing (later, other events have had their say)
ROOM_S = 300
INTERRUPTING = ("opportunity_redo_subtask", "opportunity_redo_task")


@dataclass(frozen=True)
class Suspicious:
    kind: str  # "room for nothing" or "interrupted, then cancelled"
    t_s: int  # the interruption
    task_id: str  # the task interrupted
    other: str  # the task it was made room for (room for nothing), or the cancelled one
    detail: str

    def line(self) -> str:
        return f"{self.t_s} s {self.kind}: {self.detail}"


def suspicious(p: Played) -> list[Suspicious]:
    """Every suspicious decision of the run, in time order."""
    cancels: dict[str, tuple[int, str]] = {}  # task -> (when, step) of the policy's cancel
    for d in p.decisions:
        if d.action in ("cancel", "reject") and d.task_id and d.task_id not in p.owner_cancelled:
            cancels.setdefault(d.task_id, (d.t_s, d.step))
    started: dict[str, int] = {}
    for r in p.runs:
        started.setdefault(r.task_id, r.start_s)
    found: list[Suspicious] = []
    for d in p.decisions:
        if d.action != "interrupt" or d.step not in INTERRUPTING or not d.task_id:
            continue
        for made_for in _first_planned(p, d.t_s):
            if made_for == d.task_id or made_for not in cancels:
                continue
            at, step = cancels[made_for]
            if d.t_s <= at <= d.t_s + ROOM_S and started.get(made_for, at + 1) > at:
                found.append(Suspicious("room for nothing", d.t_s, d.task_id, made_for,
                                        f"{d.task_id} interrupted for {made_for}, which was cancelled "
                                        f"{at - d.t_s} s later ({step}) before it started"))  # fmt: skip
        if d.task_id in cancels:
            at, step = cancels[d.task_id]
            if d.t_s <= at <= d.t_s + SOON_S:
                found.append(Suspicious("interrupted, then cancelled", d.t_s, d.task_id, d.task_id,
                                        f"{d.task_id} interrupted, then cancelled {at - d.t_s} s later "
                                        f"({step})"))  # fmt: skip
    return found


def _first_planned(p: Played, t_s: int) -> list[str]:
    """The tasks the plan applied at ``t_s`` (the interruption's) held for the first time."""
    seen: set[str] = set()
    now: set[str] = set()
    for at, entries in p.schedules:
        if at > t_s:
            break
        (now if at == t_s else seen).update(e.task_id for e in entries)
    # (none applied at that moment: the repair's plan was not taken)
    return sorted(now - seen)
