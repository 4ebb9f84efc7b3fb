"""Monitoring and repair, the half of the task layer's core that changes the pool
when the world does (docs/architecture.md, "Monitoring and repair").

- a specific event repairs its own task first: a lost object's task is done
  again, a subtask whose person was met elsewhere moves there;
- when the scheduler finds no plan, the slides' policy (policy.py) says what to
  try, one solve a trial, and the chosen trial is carried out;
- a task a reschedule with a cause moved is told so, briefly ("moved by the
  repair of: ..."); a task the repair decided about keeps that decision's
  reason, one it did not move keeps its own.

Functions of the task layer's :class:`~.pool.Pool`.  A repair under way is
one value, the :class:`~.held.Repairing` phase (its search, the trial in
flight, the replies so far, the plan with a task late it weighs); a trial's
reply leads to the next trial or settles the repair, and each transition
returns the phase that follows (the next trial's, or idle).
"""

from __future__ import annotations

import dataclasses

import msgspec

from opportune.components.domain.travel import TravelMap
from opportune.schemas.events import Event, Failure, Opportunity
from opportune.schemas.solve import CheckFailed, NotFound, Scheduled, SolveReply, entries_of

from .edits import min_duration_s, redone, relocated
from .held import ACTIVE, Held, Idle, Phase, Repairing, Solving, Waiting
from .history import History
from .lateness import late_by_task, late_loss, minutes_late, newly_late
from .lookahead import LookaheadRepair, Outlook, sample_futures
from .monitor import parse
from .policy import Repair, RepairKind, TaskView, Trial
from .pool import Pool, Times
from .weighed import Situation, WeighedRepair

# The repair policies a deployment may choose (the task layer's ``policy``):
# the slides' (the reference) and the one that weighs what it loses.
POLICIES: dict[str, type[Repair]] = {"slides": Repair, "weighed": WeighedRepair, "lookahead": LookaheadRepair}
# How long after an interruption the next repair protects the tasks it concerned:
# a repair that follows within this long is its consequence (the robot stopped
# elsewhere or later than the trial assumed), one later has causes of its own.
PROTECT_S = 300
# The first solve of a plan that makes a task late: the same pool, every window hard.
AS_HARD = Trial(step="", reason="every window hard")


def specific(pool: Pool, event: Event, now: int) -> None:
    """A specific event repairs its own task before the reschedule."""
    held = pool.kept.tasks.get(event.task_id) if event.task_id else None
    if event.scope != "specific" or held is None or held.state not in ACTIVE:
        return
    parameter = parse(event.parameter)
    kind = parameter.kind if parameter is not None else None
    if isinstance(event, Failure) and kind == "object":
        _redo_lost(pool, held, event, now)
    elif isinstance(event, Opportunity) and parameter is not None and kind == "person":
        _meet(pool, held, event, parameter.name, now)


def _redo_lost(pool: Pool, held: Held, event: Failure, now: int) -> None:
    """The object was lost (the coffee stolen): make it again if the window
    still allows, else cancel the task, saying why."""
    task = held.task
    latest = max(s.latest_end_s for s in task.subtasks)
    if now + min_duration_s(task, set()) > latest:
        pool.drop(held, f"{event.detail}: it cannot be done again before {latest} s", now,
                  step="cannot_be_done")  # fmt: skip
        return
    reason = f"{event.detail}: the task is done again"
    if pool.kept.running is not None and pool.kept.running.subtask.task_id == task.id:
        pool.interrupt(reason, now, "specific_repair")
    renewed, _ = redone(task)
    pool.swap(held, renewed)
    pool.decide("redo", reason, now, task_id=task.id, step="specific_repair", events=[event])


def _meet(pool: Pool, held: Held, event: Opportunity, person: str, now: int) -> None:
    """The person a pending subtask serves was met elsewhere: do it there."""
    assert pool.seen.state is not None
    where = pool.seen.state.people_seen.get(person)
    known = {loc.name for loc in pool.map.locations}
    sub = next(
        (
            s
            for s in held.task.subtasks
            if s.id not in pool.kept.completed and event.parameter in s.opportunities
        ),
        None,
    )
    if where is None or where not in known or sub is None:
        return
    reason = f"{event.detail}: {sub.id} is done there instead of at {sub.start_location}"
    if pool.kept.running is not None and pool.kept.running.subtask.id == sub.id:
        pool.interrupt(reason, now, "specific_repair")
    moved, new = relocated(held.task, sub.id, where)
    pool.swap(held, moved)
    pool.decide("relocate", reason, now, task_id=held.task.id, subtask_id=new.id, step="specific_repair",
                events=[event])  # fmt: skip


def _views(pool: Pool) -> list[TaskView]:
    return [
        TaskView(
            task_id=h.task.id,
            priority=max(s.priority for s in h.task.subtasks),
            earliest_start_s=min(s.earliest_start_s for s in h.task.subtasks),
            latest_end_s=max(s.latest_end_s for s in h.task.subtasks),
            since_s=h.task.accepted_at_s,
        )
        for h in pool.kept.tasks.values()
        if h.state in ACTIVE
    ]


def _current(pool: Pool) -> tuple[str | None, bool]:
    """The task under way (its subtask running, or some done), and whether it
    has a done subtask to redo (redoing a task whose first subtask runs is
    only step 1 again)."""
    if pool.kept.running is not None:
        held = pool.kept.tasks[pool.kept.running.subtask.task_id]
        return held.task.id, any(s.id in pool.kept.completed for s in held.task.subtasks)
    for h in pool.kept.tasks.values():
        done = [s for s in h.task.subtasks if s.id in pool.kept.completed]
        if h.state in ACTIVE and 0 < len(done) < len(h.task.subtasks):
            return h.task.id, True
    return None, False


def _new(pool: Pool) -> list[str]:
    """The tasks no schedule has held yet: what an opportunity brought (a
    VIP's task), as opposed to the tasks already planned."""
    return sorted(t for t, h in pool.kept.tasks.items() if h.state == "accepted")


def _cause(pool: Pool, causes: list[Event]) -> str:
    parts = [e.detail or e.parameter for e in causes]
    parts += [f"{t} added" for t in _new(pool)]
    return "; ".join(dict.fromkeys(parts)) or "the pool changed"


def repairable(pool: Pool, reply: CheckFailed) -> bool:
    """A check that fails only because the robot is busy with the running
    subtask is no proof the task cannot be done: interrupting it may make
    room, so the repair policy decides, not the check."""
    return pool.kept.running is not None and all(e.code == "window_passed" for e in reply.errors)


# -- leaving Solving: a reschedule with no plan, or a plan with a task late ----------


def start(pool: Pool, solving: Solving, reply: NotFound | CheckFailed, now: int) -> Phase:
    """No plan for every task: the policy says what to try, one solve a trial."""
    search = _search(pool, solving.causes, now)
    moved_by = search.cause  # what a task the repair only moves is told (not the whole story)
    if reply.method == "preprocess" and reply.detail:
        # the scheduler named the subtask that cannot fit and why, in seconds and mission
        # times: each decision of the repair (and each cancelled task's reason) says it
        why = reply.detail.removeprefix("proven infeasible before solving: ")
        search.cause = f"{search.cause} ({why})"
    pool.out.notes.append(f"no plan ({reply.solution_type}): repair on {search.kind}: {search.cause}")
    return _next_trial(pool, search, solving.causes, solving.waiting, moved_by, now)


def _search(pool: Pool, causes: list[Event], now: int) -> Repair:
    """A new search of the repair policy, on the pool as it is now (``causes``: the events it repairs)."""
    new = tuple(_new(pool))
    opportunity = new or any(isinstance(e, Opportunity) for e in causes)
    kind: RepairKind = "opportunity" if opportunity else "failure"
    current, redoable = _current(pool)
    tasks, running, cause = _views(pool), pool.kept.running is not None, _cause(pool, causes)
    protected = _protected(pool, now)
    if issubclass(pool.policy, LookaheadRepair):
        return pool.policy(kind=kind, tasks=tasks, current=current, running=running, redoable=redoable, new=new,
                           cause=cause, protected=protected, situation=_situation(pool, current, now),
                           outlook=_outlook(pool, pool.policy, now))  # fmt: skip
    if issubclass(pool.policy, WeighedRepair):
        return pool.policy(kind=kind, tasks=tasks, current=current, running=running, redoable=redoable, new=new,
                           cause=cause, protected=protected, situation=_situation(pool, current, now))  # fmt: skip
    return pool.policy(kind=kind, tasks=tasks, current=current, running=running, redoable=redoable, new=new,
                       cause=cause, protected=protected)  # fmt: skip


def _outlook(pool: Pool, policy: type[LookaheadRepair], now: int) -> Outlook:
    """The futures a look-ahead repair weighs: sampled from the history known before
    and the tasks this pool has accepted (its journal), from where the robot is."""
    state = pool.seen.state
    assert state is not None
    history = (policy.history or History()).merged((h.task for h in pool.kept.tasks.values()), now)
    seed = now * 1009 + len(pool.kept.tasks)  # the same pool at the same time: the same futures
    travel = TravelMap(pool.map, [(b.a, b.b) for b in state.blocked_paths])
    here = pool.kept.running.subtask.end_location if pool.kept.running is not None else state.location
    return Outlook(futures=sample_futures(history, now, seed), travel=travel, here=here, now=now)


def _protected(pool: Pool, now: int) -> tuple[str, ...]:
    """The tasks of the last interruption, for the repair that follows it (once)."""
    seen = pool.seen
    tasks, seen.interrupted_for = seen.interrupted_for, ()
    if now - seen.interrupted_at_s > PROTECT_S:
        return ()
    return tuple(t for t in tasks if t in pool.kept.tasks and pool.kept.tasks[t].state in ACTIVE)


# -- soft windows: done late, or what hard windows would do (lateness.py) --------


def makes_late(pool: Pool, reply: Scheduled) -> bool:
    """A plan that makes a task late (or much later), for a policy that weighs lateness."""
    if not pool.policy.weighs_lateness:
        return False  # the slides' policy takes the scheduler's plan as it is
    before = {t: h.expected_late_s for t, h in pool.kept.tasks.items()}
    return bool(newly_late(late_by_task(reply.entries), before))


def check_lateness(pool: Pool, solving: Solving, reply: Scheduled, now: int) -> Repairing:
    """The plan makes a task late: first, is there a plan with every window hard?
    If not, the policy's search runs with hard windows, and what it would
    cancel is weighed against the lateness."""
    search = _search(pool, solving.causes, now)
    request = pool.out.solve = pool.request(now, AS_HARD, hard=True)
    late = ", ".join(f"{t} {minutes_late(s)} min" for t, s in late_by_task(reply.entries).items())
    pool.out.notes.append(f"the plan makes {late} late: what would hard windows do?")
    return Repairing(search=search, trial=AS_HARD, request_id=request.request_id, causes=solving.causes,
                     moved_by=search.cause, soft_plan=reply, waiting=solving.waiting)  # fmt: skip


def _take_late(pool: Pool, repair: Repair, reply: Scheduled, waiting: Waiting, moved_by: str,
               chosen: Trial | None, now: int) -> Idle:  # fmt: skip
    """Every task kept, some late (``reply``'s plan): what hard windows would do
    (``chosen``) loses more, or has no plan (None)."""
    late = late_by_task(reply.entries)
    held = {t: h.task for t, h in pool.kept.tasks.items()}
    loss = late_loss(late, held)
    lateness = ", ".join(f"{t} done {minutes_late(s)} min late" for t, s in late.items())
    if chosen is None:
        weighed = f"{lateness}: loses {loss:g}; with every window hard no plan holds them, even with tasks cancelled"
    else:
        weighed = f"{lateness}: loses {loss:g}; {chosen.label()}: loses {repair.loss(repair.solved or chosen):g}"
    tried = repair.tried_lines()
    before = pool.expected()
    pool.apply(reply, now)
    cause = repair.cause
    pool.decide("reschedule", f"{cause}: every task kept, {lateness} (weighed: {weighed})", now,
                step="done_late", request_id=reply.request_id, tried=tried)  # fmt: skip
    for task_id, late_s in late.items():
        pool.decide("reschedule", f"{cause}: {task_id} is done {minutes_late(late_s)} min late rather than "
                    f"cancelled (weighed: {weighed})", now, task_id=task_id, step="done_late",
                    request_id=reply.request_id)  # fmt: skip
    pool.moved(before, moved_by, now)
    return Idle(waiting)


# -- Repairing: one solve a trial ---------------------------------------------------


def _next_trial(
    pool: Pool,
    search: Repair,
    causes: list[Event],
    waiting: Waiting,
    moved_by: str,
    now: int,
    soft_plan: Scheduled | None = None,
    replies: dict[Trial, SolveReply] | None = None,
) -> Phase:
    """The search's next trial asked for (repairing on), or the search out of options (idle)."""
    trial = search.next()
    if trial is None and soft_plan is not None:
        return _take_late(pool, search, soft_plan, waiting, moved_by, None, now)
    if trial is None:
        pool.decide("keep", f"{search.cause}: no plan found, even with tasks cancelled; schedule kept",
                    now, tried=search.tried_lines())  # fmt: skip
        return Idle(waiting)
    request = pool.out.solve = pool.request(now, trial, hard=soft_plan is not None)
    pool.out.notes.append(f"trial {trial.step}: {trial.reason}")
    return Repairing(search=search, trial=trial, request_id=request.request_id, causes=causes, moved_by=moved_by,
                     replies=replies if replies is not None else {}, soft_plan=soft_plan,
                     waiting=waiting)  # fmt: skip


def _situation(pool: Pool, current: str | None, now: int) -> Situation:
    """The work under way, for a policy that weighs what it loses."""
    assert pool.seen.state is not None
    spent = now - pool.kept.running.started_s if pool.kept.running is not None else 0
    done_s, whole = 0, 0
    if current is not None:
        task = pool.kept.tasks[current].task
        ran = {e.subtask_id: e.end_s - e.start_s for e in pool.kept.executed}
        done_s = sum(ran.get(s.id, 0) for s in task.subtasks if s.id in pool.kept.completed)
        planned = pool.kept.running.expected_end_s - pool.kept.running.started_s if pool.kept.running else 0
        todo = [s for s in task.subtasks if s.id not in pool.kept.completed
                and not (pool.kept.running and s.id == pool.kept.running.subtask.id)]  # fmt: skip
        whole = done_s + max(planned, spent) + sum(s.operation_s for s in todo)
    known = {loc.name for loc in pool.map.locations}
    moves = []
    for h in pool.kept.tasks.values():
        if h.state not in ACTIVE:
            continue
        for s in h.task.subtasks:
            where = pool.seen.state.people_seen.get(s.person or "")
            if (where in known and s.id not in pool.kept.completed and f"person:{s.person}" in s.opportunities
                    and s.start_location == s.end_location != where
                    and not (pool.kept.running and s.id == pool.kept.running.subtask.id)
                    and (s.depends_on is None or s.depends_on in pool.kept.completed)):  # fmt: skip
                moves.append((h.task.id, s.id, str(where)))
    return Situation(spent_s=spent, done_s=done_s, whole_s=max(1, whole), relocations=tuple(moves))


def on_reply(pool: Pool, repairing: Repairing, reply: SolveReply, feasible: bool, now: int) -> Phase:
    """The reply to the trial in flight: the next trial, or the repair settled (idle)."""
    r = repairing
    if r.trial == AS_HARD:
        if feasible:  # nothing would be cancelled: the lateness is the scheduler's trade
            plan = r.soft_plan
            assert plan is not None
            before = pool.expected()
            pool.apply(plan, now)
            rescheduled(pool, r.causes, plan, now, before)
            return Idle(r.waiting)
        return _next_trial(pool, r.search, r.causes, r.waiting, r.moved_by, now, r.soft_plan, r.replies)
    r.replies[r.trial] = reply
    entries = entries_of(reply)
    planned = frozenset(e.task_id for e in entries)
    if pool.kept.running is not None and not r.trial.interrupt:
        planned |= {pool.kept.running.subtask.task_id}
    held = {t: h.task for t, h in pool.kept.tasks.items()}
    late = late_loss(late_by_task(entries), held) if feasible else 0.0
    repair = r.search
    if feasible:
        repair.seen_plan(r.trial, list(entries))
    repair.outcome(r.trial, feasible, planned, late)
    chosen = repair.chosen
    if chosen is None:
        return _next_trial(pool, repair, r.causes, r.waiting, r.moved_by, now, r.soft_plan, r.replies)
    solved = repair.solved or chosen  # the trial whose plan carries the choice out
    soft = r.soft_plan
    if soft is not None:
        lost = late_loss(late_by_task(soft.entries), held)
        if lost < repair.loss(solved):
            return _take_late(pool, repair, soft, r.waiting, r.moved_by, chosen, now)
        lateness = ", ".join(f"{t} done {minutes_late(s)} min late" for t, s in late_by_task(soft.entries).items())
        chosen = dataclasses.replace(chosen, reason=f"{chosen.reason} (rather than {lateness}, which loses {lost:g})")
    carried = r.replies[solved]
    assert isinstance(carried, Scheduled), f"the trial chosen to carry out has no plan: {carried.solution_type}"
    _apply_trial(pool, chosen, repair, carried, r.moved_by, now)
    return Idle(r.waiting)
def _apply_trial(pool: Pool, trial: Trial, repair: Repair, reply: Scheduled, moved_by: str, now: int) -> None:
    """Carry out the trial the scheduler found a plan for, then take its plan."""
    gains = repair.gains_said()
    tried = repair.tried_lines()
    if gains:
        said = ", ".join(f"{k}: g = {v}" for k, v in gains.items())
        trial = dataclasses.replace(trial, reason=f"{trial.reason} (gains compared: {said})")
    if trial.interrupt and pool.kept.running is not None:
        if trial.step in ("opportunity_redo_subtask", "opportunity_redo_task"):
            # made room for the new tasks: the next repair keeps both sides if it can
            pool.seen.interrupted_for = (pool.kept.running.subtask.task_id, *repair.new)
            pool.seen.interrupted_at_s = now
        pool.interrupt(trial.reason, now, trial.step)
    if trial.relocate is not None:
        held = pool.holding(trial.relocate[0])
        if held is not None:
            moved, new = relocated(held.task, *trial.relocate)
            pool.swap(held, moved)
            pool.decide("relocate", trial.reason, now, task_id=held.task.id, subtask_id=new.id,
                        step=trial.step)  # fmt: skip
    if trial.redo_task is not None and pool.kept.tasks[trial.redo_task].state in ACTIVE:
        held = pool.kept.tasks[trial.redo_task]
        renewed, renamed = redone(held.task)
        pool.swap(held, renewed)
        pool.decide("redo", trial.reason, now, task_id=held.task.id, step=trial.step)
        reply = msgspec.structs.replace(
            reply,
            entries=[
                msgspec.structs.replace(e, subtask_id=renamed.get(e.subtask_id, e.subtask_id))
                for e in reply.entries
            ],
        )
    for task_id in trial.cancel:
        victim = pool.kept.tasks.get(task_id)
        if victim is not None and victim.state in ACTIVE:
            # each cancelled task is told why it was the one chosen
            why = trial.why_of(task_id) if not gains else trial.reason
            pool.drop(victim, why, now, step=trial.step, gains=gains, tried=tried)
    before = pool.expected()
    pool.apply(reply, now)
    pool.decide(
        "reschedule", trial.reason, now, step=trial.step, gains=gains, request_id=reply.request_id,
        tried=tried,
    )
    pool.moved(before, moved_by, now)


def rescheduled(pool: Pool, causes: list[Event], reply: Scheduled, now: int, before: Times) -> None:
    """A plain reschedule (a plan with every task): say why, when events caused it."""
    if causes:
        cause = _cause(pool, causes)
        pool.decide("reschedule", f"rescheduled: {cause}", now, request_id=reply.request_id)
        pool.moved(before, cause, now)
