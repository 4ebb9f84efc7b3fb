"""The task layer's pure core: the pool, one solve at a time, dispatch.

Inputs are method calls with the mission time ``now``; outputs collect in
:class:`Outbox` for the peer to send.  No Zenoh, no clock.

- ``add`` / ``cancel``   the user layer's requests (answered at once)
- ``on_state``           a generalized robot state from the subtask layer
- ``on_solve_reply``     the scheduler's answer to the request we sent
- ``step(now)``          start a solve if one is due, dispatch the next subtask

Solving is coalesced: at most one request is in flight; whatever changes
meanwhile (a task added or cancelled, a subtask finished, the world) marks the
pool dirty, and one more solve follows when the reply arrives.  A reply that
is stale is still applied to what it knows (entries of tasks gone or subtasks
done are dropped), so the robot never waits for a solve to act on the rest.

Monitoring and repair: every state goes through the :class:`Monitor`
(monitor.py), which turns changes of the parameters the scheduled tasks rely
on into events; events that arrive together (before the next solve is sent)
cause one reschedule.  Specific events repair their own task first (a stolen
coffee is made again, a delivery moves to where its person was met).  When the
scheduler finds no plan, the :class:`Repair` of policy.py says what to try
next (each trial is one more solve) until a plan exists.  A failed check
cancels the tasks it names.  Every decision is a :class:`Decision` with its
cause, and the task's reason in the pool carries it to the user's status.

The core's state (held.py) is :class:`Kept`, what the journal saves and a
restart decodes (:meth:`TaskLayer.saved`, :meth:`TaskLayer.restore`), what it
has seen of the peers below (:class:`Seen`), and its phase: :class:`Idle`,
:class:`Solving` (a reschedule in flight) or :class:`Repairing` (a repair's
trial in flight), each with only the state of that phase.  :class:`Pool`
(pool.py) owns them with the changes every part shares, and is the one
attribute of this class (``layer.pool.kept.tasks`` reads the pool).  This
class is the flow (requests, states, solves, dispatch, quotes) and the
transitions that leave Idle and Solving; repair.py (monitoring and repair, the
transitions that leave Repairing) and presence.py (the peers below coming and
going) are functions of the pool.
"""

from __future__ import annotations

import msgspec

from opportune.components.domain.subtasks import check_subtasks
from opportune.schemas.commands import StartSubtask
from opportune.schemas.common import Error
from opportune.schemas.map import Map
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.requests import Accepted, Quote, Rejected
from opportune.schemas.schedule import Schedule
from opportune.schemas.solve import (
    CheckFailed,
    NoSolutionInTime,
    NotFound,
    Scheduled,
    SolveOptions,
    SolveReply,
    SolverError,
)
from opportune.schemas.state import RobotState
from opportune.schemas.task import Task

from . import presence, repair
from .held import ACTIVE, RESEND_AFTER_STATES, Dispatched, Held, Idle, Kept, Outbox, Phase, Repairing, Solving
from .monitor import TIMEOUT_GRACE_S
from .policy import Repair
from .pool import NOT_SCHEDULED, Pool
from .quotas import NO_QUOTAS, Quotas, quota_error
from .repair import POLICIES

# Tasks not over (accepted, scheduled, running) a pool holds at most: beyond,
# a request is rejected at once ("pool_full") rather than making every solve
# slower for all (a solve of a few hundred subtasks no longer fits its time
# limit; bench/README.md, the burst).
MAX_ACTIVE_TASKS = 100
# Done and cancelled tasks the pool keeps (the newest), so that a robot that
# runs for days does not publish and save an ever larger pool.
FINISHED_KEPT = 500


class TaskLayer:
    def __init__(
        self,
        building: Map,
        robot: str,
        options: SolveOptions,
        *,
        max_active: int = MAX_ACTIVE_TASKS,
        policy: str | type[Repair] = "slides",
        quotas: Quotas = NO_QUOTAS,
    ) -> None:
        # the repair policy: the slides' (the reference), "weighed", or a class (the bench's baselines)
        chosen = POLICIES[policy] if isinstance(policy, str) else policy
        self.pool = Pool(building, robot, options, max_active, chosen, quotas)

    # -- the user layer's requests -------------------------------------------
    def add(self, task: Task, now: int) -> Accepted | Rejected:
        """Hold ``task``, or say why not.  A hand-off retried (the same task again, or a task
        of a request id the pool holds already) is answered as the first was: the task it
        made, never a second one, also after a restart (the journal keeps the request id)."""
        p = self.pool
        first = self._first_answer(task)
        if first is not None:
            return first
        if task.id in p.kept.tasks:
            return Rejected(
                errors=[
                    Error(
                        code="duplicate_task",
                        detail=f"task {task.id!r} is already in the pool",
                        where="task.id",
                    )
                ]
            )
        full = self._full() or quota_error(p.quotas, task, p.kept.tasks.values())
        if full is not None:
            return Rejected(errors=[full])
        errors = self._check_new(task)
        if errors:
            # the user layer checks requests, but this service is on the wire
            # too: a malformed task must not reach the pool and fail every solve
            return Rejected(errors=errors)
        p.kept.tasks[task.id] = Held(task=task, state="accepted", since_s=now)
        p.monitor.watch(task)
        p.changed(f"accepted {task.id} ({task.request.type} for {task.request.owner})")
        return Accepted(task_id=task.id)

    def _first_answer(self, task: Task) -> Accepted | None:
        """The answer a hand-off already got, if ``task`` repeats one the pool holds."""
        held = self.pool.kept.tasks.get(task.id)
        if held is not None and held.task == task:
            return Accepted(task_id=task.id)  # the same hand-off again (its answer was lost)
        if task.request_id is None:
            return None
        for held in self.pool.kept.tasks.values():
            if held.task.request_id == task.request_id:
                return Accepted(task_id=held.task.id)
        return None

    def _full(self) -> Error | None:
        p = self.pool
        active = sum(1 for h in p.kept.tasks.values() if h.state in ACTIVE)
        if active < p.max_active:
            return None
        return Error(
            code="pool_full",
            detail=f"the robot already holds {active} tasks not done (at most {p.max_active}): "
            "try again later, or another robot",
            where="task",
        )

    def _check_new(self, task: Task) -> list[Error]:
        p = self.pool
        known = {s.id for held in p.kept.tasks.values() for s in held.task.subtasks}
        errors = [
            Error(
                code="duplicate_subtask",
                detail=f"subtask id {s.id!r} is already in the pool",
                where=f"task.subtasks[{k}].id",
            )
            for k, s in enumerate(task.subtasks)
            if s.id in known
        ]
        errors += [
            Error(
                code="mismatch",
                detail=f"subtask {s.id!r} names task {s.task_id!r}, not {task.id!r}",
                where=f"task.subtasks[{k}].task_id",
            )
            for k, s in enumerate(task.subtasks)
            if s.task_id != task.id
        ]
        if not task.subtasks:
            errors.append(
                Error(code="empty_task", detail="a task needs at least one subtask", where="task.subtasks")
            )
        return errors + check_subtasks(
            task.subtasks, p.map, where="task.subtasks", outside=set(p.kept.completed)
        )

    def cancel(self, task_id: str, reason: str, now: int) -> Accepted | Rejected:
        held = self.pool.kept.tasks.get(task_id)
        if held is None:
            return Rejected(
                errors=[
                    Error(code="unknown_task", detail=f"no task {task_id!r} in the pool", where="task_id")
                ]
            )
        if held.state not in ACTIVE:
            return Rejected(
                errors=[
                    Error(
                        code="task_over", detail=f"task {task_id!r} is already {held.state}", where="task_id"
                    )
                ]
            )
        self.pool.drop(held, reason or "cancelled by its owner", now, events=[])  # the owner's own cause
        return Accepted(task_id=task_id)

    # -- the peers below coming and going (presence.py) -----------------------
    def on_scheduler(self, present: bool, now: int) -> None:
        presence.on_scheduler(self.pool, present, now)

    def on_robot(self, present: bool, now: int) -> None:
        presence.on_robot(self.pool, present, now)

    # -- states coming up ---------------------------------------------------
    def on_state(self, state: RobotState, now: int) -> None:
        p = self.pool
        self._on_state(state, now)
        # After the finished subtask is counted: an object handed over on
        # purpose is not an object lost.
        running = p.kept.running.subtask if p.kept.running else None
        expected = p.kept.running.expected_end_s if p.kept.running else None
        events = p.monitor.check(state, p.kept.completed, running, expected)
        if events:
            p.out.events += events
            p.phase.waiting.causes += events
            for event in events:
                repair.specific(p, event, now)
            p.changed(
                "events: "
                + "; ".join(f"{type(e).__name__.lower()} {e.parameter} ({e.detail})" for e in events)
            )

    def _on_state(self, state: RobotState, now: int) -> None:
        p, seen = self.pool, self.pool.seen
        before = seen.state
        seen.state = state
        seen.state_stale = False
        if state.running is None or state.running.subtask_id != seen.stopping:
            seen.stopping = None
        if before is None:
            p.changed(f"robot {state.robot} at {state.location}")
        elif before.blocked_paths != state.blocked_paths or before.vip_present != state.vip_present:
            p.changed("the world changed")
        done = state.finished
        running = p.kept.running
        if running is None:
            presence.reclaim(p, state, now)
            return
        again = state.running is not None and state.running.subtask_id == running.subtask.id
        if done is None or done.subtask_id != running.subtask.id or again:
            # (a subtask interrupted and started again at once: the robot still
            # reports the interrupted run as its last finished one)
            self._unacknowledged(running, state, now)
            return
        p.kept.running = None
        p.finished(running.subtask, done, now)

    def _unacknowledged(self, running: Dispatched, state: RobotState, now: int) -> None:
        p, seen = self.pool, self.pool.seen
        if state.running is not None and state.running.subtask_id == running.subtask.id:
            seen.unacknowledged = 0
            return
        seen.unacknowledged += 1
        if seen.unacknowledged >= RESEND_AFTER_STATES:
            seen.unacknowledged = 0
            p.out.commands.append(
                StartSubtask(
                    subtask=running.subtask, t_s=now, expected_end_s=max(now, running.expected_end_s)
                )
            )
            p.out.notes.append(f"the robot does not show {running.subtask.id}: command sent again")

    # -- the scheduler: leaving Solving and Repairing ---------------------------
    def on_solve_reply(self, reply: SolveReply, now: int) -> None:
        p = self.pool
        phase = p.phase
        asked = None if isinstance(phase, Idle) else phase.request_id
        if reply.request_id != asked:
            p.out.notes.append(f"ignored a reply to {reply.request_id} (waiting for {asked})")
            return
        if isinstance(phase, Repairing):
            p.phase = repair.on_reply(p, phase, reply, isinstance(reply, Scheduled), now)
        else:
            assert isinstance(phase, Solving)
            p.phase = self._solved(phase, reply, now)

    def _solved(self, solving: Solving, reply: SolveReply, now: int) -> Phase:
        """The reschedule's reply: its plan taken (idle), or a repair started."""
        p = self.pool
        match reply:
            case Scheduled() if repair.makes_late(p, reply):
                return repair.check_lateness(p, solving, reply, now)  # would it be cancelled under hard windows?
            case Scheduled():
                before = p.expected()
                p.apply(reply, now)
                repair.rescheduled(p, solving.causes, reply, now, before)
            case NoSolutionInTime():
                self._timed_out(reply, now)
            case CheckFailed() if not repair.repairable(p, reply):
                self._no_schedule(reply, now)
            case NotFound() | CheckFailed():
                return repair.start(p, solving, reply, now)
            case SolverError():
                p.out.notes.append(f"solver error, schedule kept: {reply.detail or reply.errors}")
        return Idle(solving.waiting)

    def on_solve_failed(self, error: Error) -> None:
        """No reply (the scheduler is gone, or timed out): keep the schedule and
        ask again (the peer waits for a scheduler to be alive before it does)."""
        p = self.pool
        phase = p.phase
        waiting = phase.waiting
        if not isinstance(phase, Idle):
            waiting.causes = phase.causes + waiting.causes  # they still want their reschedule
        waiting.due = True
        if isinstance(phase, Repairing):
            p.out.notes.append(f"repair abandoned (no reply): {phase.search.cause}")
        p.phase = Idle(waiting)
        p.out.notes.append(f"solve failed, schedule kept, asking again: {error.detail}")

    def _timed_out(self, reply: NoSolutionInTime, now: int) -> None:
        """No schedule within the time limit is no proof there is none: the
        schedule in force is kept (the tasks it lacks wait, saying why) rather
        than tasks cancelled for want of time; the next change asks again."""
        p = self.pool
        limit = p.options.time_limit_s
        reason = f"the scheduler found no schedule within its time limit ({limit:g} s): the schedule in force is kept"
        p.decide("keep", reason, now, request_id=reply.request_id)
        planned = {e.task_id for e in p.kept.schedule.entries}
        for held in p.kept.tasks.values():
            if held.state in ACTIVE and held.task.id not in planned:
                waiting = f"{NOT_SCHEDULED}{reason}"
                if held.reason != waiting:
                    held.reason = waiting
                    p.out.pool_changed = True

    def _no_schedule(self, reply: CheckFailed, now: int) -> None:
        p = self.pool
        active = [h for h in p.kept.tasks.values() if h.state in ACTIVE]
        named = {e.where.removeprefix("subtask "): e.detail for e in reply.errors}
        hit = [h for h in active if any(s.id in named for s in h.task.subtasks)]
        for h in hit:
            sid = next(s.id for s in h.task.subtasks if s.id in named)
            p.drop(h, f"no schedule can hold it: {named[sid]}", now, step="cannot_be_done")
        if not hit:
            p.out.notes.append(f"checks failed on the state, schedule kept: {reply.errors}")

    # -- what to do now: leaving Idle -------------------------------------------
    def step(self, now: int) -> Outbox:
        p = self.pool
        self._forget_old()
        phase = p.phase
        if isinstance(phase, Idle):
            if phase.waiting.due and p.seen.state is not None and not p.pending():
                # nothing to schedule: no need to ask
                phase.waiting.due = False
                if p.kept.schedule.entries:
                    p.kept.schedule = Schedule(robot=p.robot, computed_at_s=now)
                    p.out.pool_changed = True
            seen = p.seen
            ready = seen.state is not None and not seen.state_stale and seen.scheduler_present
            if phase.waiting.due and ready:
                p.phase = self._ask(phase, now)
        # (repairing: its solves come from its replies; nothing else is asked)
        self._dispatch(now)
        return p.flush()

    def _ask(self, idle: Idle, now: int) -> Solving:
        """Idle with something due: a reschedule of the pool as it is, for the events waiting."""
        p = self.pool
        request = p.out.solve = p.request(now)
        return Solving(request_id=request.request_id, causes=idle.waiting.causes)

    def _forget_old(self) -> None:
        """Past FINISHED_KEPT finished tasks, the oldest leave the pool (and the journal)."""
        kept = self.pool.kept
        finished = [h for h in kept.tasks.values() if h.state not in ACTIVE]
        if len(finished) <= FINISHED_KEPT:
            return
        finished.sort(key=lambda h: h.since_s)
        for held in finished[: len(finished) - FINISHED_KEPT]:
            del kept.tasks[held.task.id]
            for sub in held.task.subtasks:
                kept.completed.pop(sub.id, None)
                kept.started.pop(sub.id, None)
        self.pool.out.pool_changed = True

    def _dispatch(self, now: int) -> None:
        p, kept, seen = self.pool, self.pool.kept, self.pool.seen
        if not seen.robot_present:
            return
        if kept.running is not None or seen.state is None:
            return
        if seen.state.running is not None and seen.state.running.subtask_id != seen.stopping:
            return
        nxt = next((e for e in kept.schedule.entries if e.subtask_id not in kept.completed), None)
        # (the running subtask is first in the schedule; nothing runs here, so this is the next one)
        if nxt is None or nxt.start_s > now:
            return
        sub = next(s for s in p.pending() if s.id == nxt.subtask_id)
        # Dispatched much later than planned (the chain before it ran late), it
        # still needs its planned duration: expect its end that much later, or
        # it would time out for a delay that is not its own.  A few seconds'
        # delay is within the monitor's grace and moves nothing.
        late = now - nxt.start_s
        expected = nxt.end_s + (late if late > TIMEOUT_GRACE_S else 0)
        running = kept.running = Dispatched(subtask=sub, started_s=now, expected_end_s=max(expected, now))
        seen.unacknowledged = 0
        kept.started[sub.id] = now
        # The running subtask stays first in the published schedule, with its real start.
        p.set_entries(
            [
                p.running_entry() if e.subtask_id == sub.id else e
                for e in kept.schedule.entries
                if e.subtask_id not in kept.completed
            ]
        )
        p.set_state(kept.tasks[sub.task_id], "running", now)
        p.out.commands.append(StartSubtask(subtask=sub, t_s=now, expected_end_s=running.expected_end_s))
        p.out.notes.append(f"dispatch {sub.id} at {now}")
        if not isinstance(p.phase, Idle):
            p.phase.waiting.due = True  # the reply under way assumed the robot idle

    # -- what it holds, up ------------------------------------------------------
    def snapshot(self, now: int) -> Snapshot:
        return Snapshot(pool=self.task_pool(now), schedule=self.pool.kept.schedule, state=self.pool.seen.state)

    def task_pool(self, now: int) -> TaskPool:
        """The pool as published up (``data/pool``)."""
        kept = self.pool.kept
        tasks = [PooledTask(**msgspec.structs.asdict(h)) for h in kept.tasks.values()]  # the same fields
        return TaskPool(robot=self.pool.robot, t_s=now, tasks=tasks, executed=list(kept.executed))

    # -- the journal (journal.py): resuming is decoding -------------------------
    def saved(self) -> Kept:
        """What a restarted task layer needs to go on where this one stopped (a copy)."""
        return self.pool.kept.copy()

    def restore(self, saved: Kept, now: int) -> None:
        """Take back the pool a previous task layer of this mission saved.

        The robot's next state says what became of the running subtask (still
        running, finished, or unknown to a robot that restarted too: then it is
        commanded again); one solve follows, from the saved order."""
        p = self.pool
        kept = p.kept = saved.copy()
        for held in kept.tasks.values():
            if held.state in ACTIVE:
                p.monitor.watch(held.task)
        active = sum(1 for h in kept.tasks.values() if h.state in ACTIVE)
        p.changed(
            f"restored from the journal: {len(kept.tasks)} tasks ({active} active), "
            f"{len(kept.completed)} subtasks done, running {kept.running.subtask.id if kept.running else 'nothing'}"
        )

    # -- a fleet's price of a task (docs/fleet.md) ----------------------------------
    def quote(self, task: Task, now: int) -> Quote | Rejected:
        """The solve this layer would send now without ``task`` and the one with
        it, so that a fleet can price the task on this robot (the difference of
        the two objectives).  It computes, changing nothing: the pool, the
        causes of the next reschedule, the solve count and the running
        subtask's expected end are as they were."""
        p = self.pool
        if p.seen.state is None:
            return Rejected(errors=[Error(code="no_state", detail="no robot state yet", where="task")])
        full = self._full()  # a full robot prices nothing: the fleet asks another
        errors = ([full] if full else []) + self._check_new(task)
        if task.id in p.kept.tasks:
            errors.insert(0, Error(code="duplicate_task", detail=f"task {task.id!r} is in the pool",
                                   where="task.id"))  # fmt: skip
        if errors:
            return Rejected(errors=errors)
        with_it = {**p.kept.tasks, task.id: Held(task=task, state="accepted", since_s=now)}
        rid = f"{p.robot}-quote-{task.id}"  # the scheduler's log tells quotes from solves
        without = p.request(now, sent=False)  # not sent: the events waiting stay for the real reschedule
        with_task = p.request(now, tasks=with_it, sent=False)
        return Quote(without=msgspec.structs.replace(without, request_id=f"{rid}-without"),
                     with_task=msgspec.structs.replace(with_task, request_id=f"{rid}-with"))  # fmt: skip
