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

The core's state is two values (held.py): :class:`Kept`, what the journal
saves and a restart decodes (:meth:`TaskLayer.saved`, :meth:`TaskLayer.restore`),
and :class:`Working`, what a restart forgets.  :class:`Pool` (pool.py) owns
them with the changes every part shares; this class is the flow (requests,
states, solves, dispatch, quotes), repair.py (monitoring and repair) and
presence.py (the peers below coming and going) are functions of the pool.
"""

from __future__ import annotations

import msgspec

from opportune.components.domain.subtasks import check_subtasks
from opportune.schemas.commands import StartSubtask
from opportune.schemas.common import Error
from opportune.schemas.map import Map
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.requests import Accepted, Quote, Rejected
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.solve import (
    CheckFailed,
    NoSolutionInTime,
    NotFound,
    Scheduled,
    SolveOptions,
    SolveReply,
)
from opportune.schemas.state import RobotState
from opportune.schemas.task import Task

from . import presence, repair
from .held import ACTIVE, RESEND_AFTER_STATES, Dispatched, Held, Kept, Outbox, Working
from .monitor import TIMEOUT_GRACE_S
from .policy import Repair, Trial
from .pool import Pool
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
    ) -> None:
        # the repair policy: the slides' (the reference), "weighed", or a class (the bench's baselines)
        chosen = POLICIES[policy] if isinstance(policy, str) else policy
        self.pooled = Pool(building, robot, options, max_active, chosen)

    # -- the state, read ------------------------------------------------------
    @property
    def kept(self) -> Kept:
        """What the journal saves (read it; the core changes it)."""
        return self.pooled.kept

    @property
    def work(self) -> Working:
        """What a restart forgets (read it; the core changes it)."""
        return self.pooled.work

    @property
    def robot(self) -> str:
        return self.pooled.robot

    @property
    def tasks(self) -> dict[str, Held]:
        return self.pooled.kept.tasks

    @property
    def schedule(self) -> Schedule:
        return self.pooled.kept.schedule

    @property
    def executed(self) -> list[ScheduledSubtask]:
        return self.pooled.kept.executed

    @property
    def running(self) -> Dispatched | None:
        return self.pooled.kept.running

    @property
    def solves(self) -> int:
        return self.pooled.kept.solves

    @property
    def state(self) -> RobotState | None:
        return self.pooled.work.state

    @property
    def in_flight(self) -> str | None:
        return self.pooled.work.in_flight

    @property
    def trial(self) -> Trial | None:
        """The repair's trial the solve in flight is for (None: a plain reschedule)."""
        return self.pooled.work.trial

    @property
    def scheduler_present(self) -> bool:
        return self.pooled.work.scheduler_present

    @property
    def robot_present(self) -> bool:
        return self.pooled.work.robot_present

    # -- the user layer's requests -------------------------------------------
    def add(self, task: Task, now: int) -> Accepted | Rejected:
        p = self.pooled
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
        full = self._full()
        if full is not None:
            return Rejected(errors=[full])
        errors = self._check_new(task)
        if errors:
            # the user layer checks requests, but this service is on the wire
            # too: a malformed task must not reach the pool and fail every solve
            return Rejected(errors=errors)
        p.kept.tasks[task.id] = Held(task=task, state="accepted", since_s=now)
        p.work.monitor.watch(task)
        p.changed(f"accepted {task.id} ({task.request.type} for {task.request.owner})")
        return Accepted(task_id=task.id)

    def _full(self) -> Error | None:
        p = self.pooled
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
        p = self.pooled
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
        held = self.pooled.kept.tasks.get(task_id)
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
        self.pooled.drop(held, reason or "cancelled by its owner", now, events=[])  # the owner's own cause
        return Accepted(task_id=task_id)

    # -- the peers below coming and going (presence.py) -----------------------
    def on_scheduler(self, present: bool, now: int) -> None:
        presence.on_scheduler(self.pooled, present, now)

    def on_robot(self, present: bool, now: int) -> None:
        presence.on_robot(self.pooled, present, now)

    # -- states coming up ---------------------------------------------------
    def on_state(self, state: RobotState, now: int) -> None:
        p = self.pooled
        self._on_state(state, now)
        # After the finished subtask is counted: an object handed over on
        # purpose is not an object lost.
        running = p.kept.running.subtask if p.kept.running else None
        expected = p.kept.running.expected_end_s if p.kept.running else None
        events = p.work.monitor.check(state, p.kept.completed, running, expected)
        if events:
            p.work.out.events += events
            p.work.causes += events
            for event in events:
                repair.specific(p, event, now)
            p.changed(
                "events: "
                + "; ".join(f"{type(e).__name__.lower()} {e.parameter} ({e.detail})" for e in events)
            )

    def _on_state(self, state: RobotState, now: int) -> None:
        p, work = self.pooled, self.pooled.work
        before = work.state
        work.state = state
        work.state_stale = False
        if state.running is None or state.running.subtask_id != work.stopping:
            work.stopping = None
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
        work = self.pooled.work
        if state.running is not None and state.running.subtask_id == running.subtask.id:
            work.unacknowledged = 0
            return
        work.unacknowledged += 1
        if work.unacknowledged >= RESEND_AFTER_STATES:
            work.unacknowledged = 0
            work.out.commands.append(
                StartSubtask(
                    subtask=running.subtask, t_s=now, expected_end_s=max(now, running.expected_end_s)
                )
            )
            work.out.notes.append(f"the robot does not show {running.subtask.id}: command sent again")

    # -- the scheduler ------------------------------------------------------
    def on_solve_reply(self, reply: SolveReply, now: int) -> None:
        p, work = self.pooled, self.pooled.work
        if reply.request_id != work.in_flight:
            work.out.notes.append(f"ignored a reply to {reply.request_id} (waiting for {work.in_flight})")
            return
        work.in_flight = None
        if work.repair is not None and work.trial is not None:
            repair.on_reply(p, reply, now)
            return
        match reply:
            case Scheduled() if repair.makes_late(p, reply):
                repair.check_lateness(p, reply, now)  # would it be cancelled under hard windows?
            case Scheduled():
                before = p.expected()
                p.apply(reply, now)
                repair.rescheduled(p, reply, now, before)
            case NoSolutionInTime():
                self._timed_out(reply, now)
            case CheckFailed() if not repair.repairable(p, reply):
                self._no_schedule(reply, now)
            case NotFound() | CheckFailed():
                repair.start(p, reply, now)
            case _:
                work.out.notes.append(f"solver error, schedule kept: {reply.detail or reply.errors}")

    def on_solve_failed(self, error: Error) -> None:
        """No reply (the scheduler is gone, or timed out): keep the schedule and
        ask again (the peer waits for a scheduler to be alive before it does)."""
        work = self.pooled.work
        work.in_flight = None
        work.dirty = True
        work.causes = work.asked_for + work.causes  # they still want their reschedule
        work.asked_for = []
        if work.repair is not None:
            work.out.notes.append(f"repair abandoned (no reply): {work.repair.cause}")
            repair.end(self.pooled)
        work.out.notes.append(f"solve failed, schedule kept, asking again: {error.detail}")

    def _timed_out(self, reply: NoSolutionInTime, now: int) -> None:
        """No schedule within the time limit is no proof there is none: the
        schedule in force is kept (the tasks it lacks wait, saying why) rather
        than tasks cancelled for want of time; the next change asks again."""
        p = self.pooled
        limit = p.options.time_limit_s
        reason = f"the scheduler found no schedule within its time limit ({limit:g} s): the schedule in force is kept"
        p.decide("keep", reason, now, request_id=reply.request_id)
        planned = {e.task_id for e in p.kept.schedule.entries}
        for held in p.kept.tasks.values():
            if held.state in ACTIVE and held.task.id not in planned:
                waiting = f"not scheduled yet: {reason}"
                if held.reason != waiting:
                    held.reason = waiting
                    p.work.out.pool_changed = True
        p.work.asked_for = []

    def _no_schedule(self, reply: CheckFailed, now: int) -> None:
        p = self.pooled
        active = [h for h in p.kept.tasks.values() if h.state in ACTIVE]
        named = {e.where.removeprefix("subtask ") for e in reply.errors}
        hit = [h for h in active if any(s.id in named for s in h.task.subtasks)]
        why = {e.where.removeprefix("subtask "): e.detail for e in reply.errors}
        for h in hit:
            sid = next(s.id for s in h.task.subtasks if s.id in named)
            p.drop(h, f"no schedule can hold it: {why[sid]}", now, step="cannot_be_done")
        if not hit:
            p.work.out.notes.append(f"checks failed on the state, schedule kept: {reply.errors}")

    # -- what to do now -----------------------------------------------------
    def step(self, now: int) -> Outbox:
        p, work = self.pooled, self.pooled.work
        self._forget_old()
        if work.repair is not None:
            self._dispatch(now)  # the repair's solves come from its replies; nothing else is asked
            out, work.out = work.out, Outbox()
            return out
        if work.dirty and work.in_flight is None and work.state is not None and not p.pending():
            # nothing to schedule: no need to ask
            work.dirty = False
            if p.kept.schedule.entries:
                p.kept.schedule = Schedule(robot=p.robot, computed_at_s=now)
                work.out.pool_changed = True
        ready = work.state is not None and not work.state_stale and work.scheduler_present
        if work.dirty and work.in_flight is None and ready:
            work.out.solve = p.request(now)
            work.in_flight = work.out.solve.request_id
            work.dirty = False
        self._dispatch(now)
        out, work.out = work.out, Outbox()
        return out

    def _forget_old(self) -> None:
        """Past FINISHED_KEPT finished tasks, the oldest leave the pool (and the journal)."""
        kept = self.pooled.kept
        finished = [h for h in kept.tasks.values() if h.state not in ACTIVE]
        if len(finished) <= FINISHED_KEPT:
            return
        finished.sort(key=lambda h: h.since_s)
        for held in finished[: len(finished) - FINISHED_KEPT]:
            del kept.tasks[held.task.id]
            for sub in held.task.subtasks:
                kept.completed.pop(sub.id, None)
                kept.started.pop(sub.id, None)
        self.pooled.work.out.pool_changed = True

    def _dispatch(self, now: int) -> None:
        p, kept, work = self.pooled, self.pooled.kept, self.pooled.work
        if not work.robot_present:
            return
        if kept.running is not None or work.state is None:
            return
        if work.state.running is not None and work.state.running.subtask_id != work.stopping:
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
        work.unacknowledged = 0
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
        work.out.commands.append(StartSubtask(subtask=sub, t_s=now, expected_end_s=running.expected_end_s))
        work.out.notes.append(f"dispatch {sub.id} at {now}")
        if work.in_flight is not None:
            work.dirty = True  # the reply under way assumed the robot idle

    # -- what it holds, up ------------------------------------------------------
    def snapshot(self, now: int) -> Snapshot:
        return Snapshot(pool=self.pool(now), schedule=self.schedule, state=self.state)

    def pool(self, now: int) -> TaskPool:
        kept = self.pooled.kept
        tasks = [PooledTask(**msgspec.structs.asdict(h)) for h in kept.tasks.values()]  # the same fields
        return TaskPool(robot=self.robot, t_s=now, tasks=tasks, executed=list(kept.executed))

    # -- the journal (journal.py): resuming is decoding -------------------------
    def saved(self) -> Kept:
        """What a restarted task layer needs to go on where this one stopped (a copy)."""
        return self.pooled.kept.copy()

    def restore(self, saved: Kept, now: int) -> None:
        """Take back the pool a previous task layer of this mission saved.

        The robot's next state says what became of the running subtask (still
        running, finished, or unknown to a robot that restarted too: then it is
        commanded again); one solve follows, from the saved order."""
        p = self.pooled
        kept = p.kept = saved.copy()
        for held in kept.tasks.values():
            if held.state in ACTIVE:
                p.work.monitor.watch(held.task)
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
        p = self.pooled
        if p.work.state is None:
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
