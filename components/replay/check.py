"""``opportune replay --check``: the scheduler's decisions, re-made offline.

The task layer publishes every SolveRequest it sends and the SolveReply it
gets (``data/solve/request``, ``data/solve/reply``: the rows ``topics.SOLVE_REQUEST``, ``SOLVE_REPLY``).  Each recorded request is
solved again with :func:`opportune.components.scheduler.solve_request` and the
result compared with the recorded reply: solution type, objective, and the
order of the subtasks.  Any difference is a change of behaviour -- or a solve
that hit its time limit, which the report says, since a time limit makes a
solve depend on the machine's speed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from opportune.schemas import topics
from opportune.schemas.codec import decode
from opportune.schemas.solve import (
    NoSolutionInTime,
    Scheduled,
    SolveReply,
    SolveRequest,
    TimeLimitFeasible,
    entries_of,
)

from .reading import Recording


@dataclass(frozen=True)
class Decision:
    request_id: str
    recorded: SolveReply
    now: SolveReply
    differences: list[str]


def pairs(recording: Recording) -> tuple[list[tuple[SolveRequest, SolveReply | None]], list[str]]:
    """Each recorded request with its recorded reply (None if it never came); problems seen."""
    replies: dict[str, SolveReply] = {}
    problems: list[str] = []
    for m in recording.of(topics.SOLVE_REPLY):
        reply = decode(m.data, SolveReply)
        replies[reply.request_id] = reply
    out = []
    for m in recording.of(topics.SOLVE_REQUEST):
        request = decode(m.data, SolveRequest)
        answered = replies.get(request.request_id)
        if answered is None:
            problems.append(
                f"{request.request_id}: no recorded reply (the solve failed, or the recording stopped first)"
            )
        out.append((request, answered))
    return out, problems


def objective_of(reply: SolveReply) -> int | None:
    """The objective of a reply with a schedule; None without one."""
    return reply.objective if isinstance(reply, Scheduled) else None


def compare(recorded: SolveReply, now: SolveReply) -> list[str]:
    diffs = []
    if type(recorded) is not type(now):
        diffs.append(f"solution type {recorded.solution_type} -> {now.solution_type}")
    if objective_of(recorded) != objective_of(now):
        diffs.append(f"objective {objective_of(recorded)} -> {objective_of(now)}")
    old = [e.subtask_id for e in entries_of(recorded)]
    new = [e.subtask_id for e in entries_of(now)]
    if old != new:
        diffs.append(f"order {', '.join(old) or '(none)'} -> {', '.join(new) or '(none)'}")
    if diffs and any(isinstance(r, TimeLimitFeasible | NoSolutionInTime) for r in (recorded, now)):
        diffs.append("(a time limit was hit: the result depends on the machine's speed)")
    return diffs


def check(
    recording: Recording, progress: Callable[[int, int, Decision], None] | None = None
) -> tuple[list[Decision], list[str]]:
    """Re-solve every recorded request; (every decision, problems)."""
    from opportune.components.scheduler import solve_request

    todo, problems = pairs(recording)
    answered = [(req, rep) for req, rep in todo if rep is not None]
    decisions = []
    for k, (request, recorded) in enumerate(answered, 1):
        now = solve_request(request)
        d = Decision(request.request_id, recorded, now, compare(recorded, now))
        decisions.append(d)
        if progress is not None:
            progress(k, len(answered), d)
    return decisions, problems
