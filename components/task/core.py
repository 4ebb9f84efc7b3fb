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

When no schedule exists, this layer applies a minimal policy until the repair
policy of the monitor lands: a failed check cancels the tasks it names; an
infeasible pool cancels the newest task that was never scheduled, else the
lowest-priority task not under way.  Each cancellation says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from opportune.schemas.commands import InterruptSubtask, StartSubtask, SubtaskCommand
from opportune.schemas.common import Error
from opportune.schemas.map import Map
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.requests import Accepted, Rejected
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.solve import FAMILY, SolveOptions, SolveReply, SolveRequest
from opportune.schemas.state import RobotState, RunningSubtask
from opportune.schemas.status import TaskState
from opportune.schemas.task import Subtask, Task

ACTIVE: frozenset[TaskState] = frozenset({"accepted", "scheduled", "running"})
EXECUTED_KEPT = 500  # the pool message keeps this many executed subtasks


@dataclass
class Held:
    """A task in the pool."""

    task: Task
    state: TaskState
    since_s: int
    expected_start_s: int | None = None
    expected_end_s: int | None = None
    reason: str = ""


@dataclass
class Dispatched:
    """The subtask commanded down and not yet finished."""

    subtask: Subtask
    started_s: int
    expected_end_s: int
    unacknowledged: int = 0  # robot states since that show neither it running nor it finished


# After this many robot states that do not show the dispatched subtask, the
# command is taken as lost and sent again (the robot ignores a repeated start).
RESEND_AFTER_STATES = 5


@dataclass
class Outbox:
    solve: SolveRequest | None = None
    commands: list[SubtaskCommand] = field(default_factory=list)
    pool_changed: bool = False
    notes: list[str] = field(default_factory=list)  # decisions, for the log


class TaskLayer:
    def __init__(self, building: Map, robot: str, options: SolveOptions) -> None:
        self.map = building
        self.robot = robot
        self.options = options
        self.tasks: dict[str, Held] = {}
        self.completed: dict[str, int] = {}  # subtask id -> end time
        self.executed: list[ScheduledSubtask] = []
        self.state: RobotState | None = None
        self.running: Dispatched | None = None
        self._started: dict[str, int] = {}  # subtask id -> when it was dispatched
        self.schedule = Schedule(robot=robot)
        self.in_flight: str | None = None  # request id of the solve under way
        self.dirty = False
        self.solves = 0
        self.out = Outbox()

    # -- the user layer's requests -------------------------------------------
    def add(self, task: Task, now: int) -> Accepted | Rejected:
        if task.id in self.tasks:
            return Rejected(
                errors=[
                    Error(
                        code="duplicate_task",
                        detail=f"task {task.id!r} is already in the pool",
                        where="task.id",
                    )
                ]
            )
        self.tasks[task.id] = Held(task=task, state="accepted", since_s=now)
        self._changed(f"accepted {task.id} ({task.request.type} for {task.request.owner})")
        return Accepted(task_id=task.id)

    def cancel(self, task_id: str, reason: str, now: int) -> Accepted | Rejected:
        held = self.tasks.get(task_id)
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
        self._drop(held, reason or "cancelled by its owner", now)
        return Accepted(task_id=task_id)

    # -- states coming up ---------------------------------------------------
    def on_state(self, state: RobotState, now: int) -> None:
        before = self.state
        self.state = state
        if before is None:
            self._changed(f"robot {state.robot} at {state.location}")
        elif before.blocked_paths != state.blocked_paths or before.vip_present != state.vip_present:
            self._changed("the world changed")
        done = state.finished
        if self.running is None:
            return
        if done is None or done.subtask_id != self.running.subtask.id:
            self._unacknowledged(state, now)
            return
        sub, self.running = self.running.subtask, None
        held = self.tasks.get(sub.task_id)
        self._set_entries([e for e in self.schedule.entries if e.subtask_id != sub.id])
        if done.outcome == "done":
            self.completed[sub.id] = done.t_s
            self.executed.append(
                ScheduledSubtask(
                    subtask_id=sub.id,
                    task_id=sub.task_id,
                    start_s=self._started.pop(sub.id, done.t_s),
                    end_s=done.t_s,
                    start_location=sub.start_location,
                    end_location=sub.end_location,
                    priority=sub.priority,
                )
            )
            del self.executed[:-EXECUTED_KEPT]
            if (
                held is not None
                and held.state in ACTIVE
                and all(s.id in self.completed for s in held.task.subtasks)
            ):
                self._set(held, "done", done.t_s)
                held.expected_end_s = done.t_s
            self._changed(f"{sub.id} done at {done.t_s}")
        elif done.outcome == "failed" and held is not None and held.state in ACTIVE:
            self._drop(held, f"subtask {sub.id} failed: {done.detail}", now)
        else:
            self._changed(f"{sub.id} {done.outcome}")

    def _unacknowledged(self, state: RobotState, now: int) -> None:
        assert self.running is not None
        running = self.running
        if state.running is not None and state.running.subtask_id == running.subtask.id:
            running.unacknowledged = 0
            return
        running.unacknowledged += 1
        if running.unacknowledged >= RESEND_AFTER_STATES:
            running.unacknowledged = 0
            self.out.commands.append(
                StartSubtask(
                    subtask=running.subtask, t_s=now, expected_end_s=max(now, running.expected_end_s)
                )
            )
            self.out.notes.append(f"the robot does not show {running.subtask.id}: command sent again")

    # -- the scheduler ------------------------------------------------------
    def on_solve_reply(self, reply: SolveReply, now: int) -> None:
        if reply.request_id != self.in_flight:
            self.out.notes.append(f"ignored a reply to {reply.request_id} (waiting for {self.in_flight})")
            return
        self.in_flight = None
        family = FAMILY[reply.solution_type]
        if reply.entries or family in ("optimal", "suboptimal"):
            self._apply(reply, now)
        elif family in ("not_found", "check_failed"):
            self._no_schedule(reply, now)
        else:
            self.out.notes.append(f"solver error, schedule kept: {reply.detail or reply.errors}")

    def on_solve_failed(self, error: Error) -> None:
        """No reply (the scheduler is gone, or timed out): keep the schedule and
        ask again (the peer waits for a scheduler to be alive before it does)."""
        self.in_flight = None
        self.dirty = True
        self.out.notes.append(f"solve failed, schedule kept, asking again: {error.detail}")

    # -- what to do now -----------------------------------------------------
    def step(self, now: int) -> Outbox:
        if self.dirty and self.in_flight is None and self.state is not None and not self._pending():
            # nothing to schedule: no need to ask
            self.dirty = False
            if self.schedule.entries:
                self.schedule = Schedule(robot=self.robot, computed_at_s=now)
                self.out.pool_changed = True
        if self.dirty and self.in_flight is None and self.state is not None:
            self.out.solve = self._request(now)
            self.in_flight = self.out.solve.request_id
            self.dirty = False
        self._dispatch(now)
        out, self.out = self.out, Outbox()
        return out

    def snapshot(self, now: int) -> Snapshot:
        return Snapshot(pool=self.pool(now), schedule=self.schedule, state=self.state)

    def pool(self, now: int) -> TaskPool:
        return TaskPool(
            robot=self.robot,
            t_s=now,
            tasks=[
                PooledTask(
                    task=h.task,
                    state=h.state,
                    since_s=h.since_s,
                    expected_start_s=h.expected_start_s,
                    expected_end_s=h.expected_end_s,
                    reason=h.reason,
                )
                for h in self.tasks.values()
            ],
            executed=list(self.executed),
        )

    # -- inside -------------------------------------------------------------
    def _changed(self, note: str) -> None:
        self.dirty = True
        self.out.pool_changed = True
        self.out.notes.append(note)

    def _set(self, held: Held, state: TaskState, now: int) -> None:
        if held.state != state:
            held.state, held.since_s = state, now
            self.out.pool_changed = True

    def _drop(self, held: Held, reason: str, now: int) -> None:
        self._set(held, "cancelled", now)
        held.reason = reason
        if self.running is not None and self.running.subtask.task_id == held.task.id:
            sid = self.running.subtask.id
            self.out.commands.append(InterruptSubtask(subtask_id=sid, t_s=now, reason=reason))
            self.running = None  # the robot stops where it is; its next state says where
        self._set_entries([e for e in self.schedule.entries if e.task_id != held.task.id])
        self._changed(f"cancelled {held.task.id}: {reason}")

    def _pending(self) -> list[Subtask]:
        return [
            s
            for h in self.tasks.values()
            if h.state in ACTIVE
            for s in h.task.subtasks
            if s.id not in self.completed
        ]

    def _request(self, now: int) -> SolveRequest:
        assert self.state is not None
        self.solves += 1
        state = self.state
        running = None
        if self.running is not None:
            # Our own view of the running subtask: the robot's state may not show
            # it yet, and the scheduler must start the chain after it.
            robot_view = state.running
            expected = self.running.expected_end_s
            if robot_view is not None and robot_view.subtask_id == self.running.subtask.id:
                expected = robot_view.expected_end_s
            running = RunningSubtask(
                subtask_id=self.running.subtask.id,
                started_at_s=self.running.started_s,
                expected_end_s=max(now, expected),
                end_location=self.running.subtask.end_location,
            )
        # Every subtask of the active tasks; the done ones come with their end
        # times (a dependent's cool-down counts from there).
        subtasks = [s for h in self.tasks.values() if h.state in ACTIVE for s in h.task.subtasks]
        completed = {s.id: self.completed[s.id] for s in subtasks if s.id in self.completed}
        return SolveRequest(
            request_id=f"{self.robot}-solve-{self.solves}",
            map=self.map,
            subtasks=subtasks,
            state=RobotState(
                robot=state.robot,
                t_s=now,
                location=state.location,
                held_objects=state.held_objects,
                people_seen=state.people_seen,
                blocked_paths=state.blocked_paths,
                vip_present=state.vip_present,
                running=running,
            ),
            now_s=now,
            completed=completed,
            options=self.options,
        )

    def _apply(self, reply: SolveReply, now: int) -> None:
        pending = {s.id for s in self._pending()}
        running_id = self.running.subtask.id if self.running else None
        entries = [e for e in reply.entries if e.subtask_id in pending and e.subtask_id != running_id]
        self.schedule = Schedule(
            robot=self.robot,
            computed_at_s=reply.now_s,
            entries=([self._running_entry()] if self.running else []) + entries,
            objective=reply.objective or 0,
        )
        for held in self.tasks.values():
            if held.state not in ACTIVE:
                continue
            mine = [e for e in entries if e.task_id == held.task.id]
            starts = [e.start_s for e in mine]
            ends = [e.end_s for e in mine]
            if self.running is not None and self.running.subtask.task_id == held.task.id:
                starts.append(self.running.started_s)
                ends.append(self.running.expected_end_s)
            if not ends:
                continue
            start = min(starts) if held.state != "running" else held.expected_start_s
            if (start, max(ends)) != (held.expected_start_s, held.expected_end_s):
                held.expected_start_s, held.expected_end_s = start, max(ends)
                self.out.pool_changed = True
            if held.state == "accepted":
                self._set(held, "scheduled", now)
        self.out.notes.append(
            f"schedule {reply.request_id}: {reply.solution_type}, {len(entries)} entries, objective {reply.objective}"
        )

    def _running_entry(self) -> ScheduledSubtask:
        assert self.running is not None
        sub = self.running.subtask
        return ScheduledSubtask(
            subtask_id=sub.id,
            task_id=sub.task_id,
            start_s=self.running.started_s,
            end_s=self.running.expected_end_s,
            start_location=sub.start_location,
            end_location=sub.end_location,
            priority=sub.priority,
        )

    def _set_entries(self, entries: list[ScheduledSubtask]) -> None:
        self.schedule = Schedule(
            robot=self.robot,
            computed_at_s=self.schedule.computed_at_s,
            entries=entries,
            objective=self.schedule.objective,
        )
        self.out.pool_changed = True

    def _no_schedule(self, reply: SolveReply, now: int) -> None:
        active = [h for h in self.tasks.values() if h.state in ACTIVE]
        if reply.solution_type == "check_failed":
            named = {e.where.removeprefix("subtask ") for e in reply.errors}
            hit = [h for h in active if any(s.id in named for s in h.task.subtasks)]
            why = {e.where.removeprefix("subtask "): e.detail for e in reply.errors}
            for h in hit:
                sid = next(s.id for s in h.task.subtasks if s.id in named)
                self._drop(h, f"no schedule can hold it: {why[sid]}", now)
            if not hit:
                self.out.notes.append(f"checks failed on the state, schedule kept: {reply.errors}")
            return
        fresh = [h for h in active if h.state == "accepted"]
        if fresh:
            victim = max(fresh, key=lambda h: h.since_s)
            self._drop(victim, f"no feasible schedule with it ({reply.solution_type})", now)
            return
        running_task = self.running.subtask.task_id if self.running else None
        waiting = [h for h in active if h.task.id != running_task]
        if waiting:
            victim = min(waiting, key=lambda h: (h.task.subtasks[0].priority, -h.since_s))
            self._drop(
                victim, f"no feasible schedule: the lowest priority task goes ({reply.solution_type})", now
            )
        else:
            self.out.notes.append(f"no schedule for the running task alone ({reply.solution_type})")

    def _dispatch(self, now: int) -> None:
        if self.running is not None or self.state is None or self.state.running is not None:
            return
        nxt = next((e for e in self.schedule.entries if e.subtask_id not in self.completed), None)
        # (the running subtask is first in the schedule; nothing runs here, so this is the next one)
        if nxt is None or nxt.start_s > now:
            return
        sub = next(s for s in self._pending() if s.id == nxt.subtask_id)
        self.running = Dispatched(subtask=sub, started_s=now, expected_end_s=max(nxt.end_s, now))
        self._started[sub.id] = now
        # The running subtask stays first in the published schedule, with its real start.
        self._set_entries(
            [
                self._running_entry() if e.subtask_id == sub.id else e
                for e in self.schedule.entries
                if e.subtask_id not in self.completed
            ]
        )
        held = self.tasks[sub.task_id]
        self._set(held, "running", now)
        self.out.commands.append(
            StartSubtask(subtask=sub, t_s=now, expected_end_s=self.running.expected_end_s)
        )
        self.out.notes.append(f"dispatch {sub.id} at {now}")
        if self.in_flight is not None:
            self.dirty = True  # the reply under way assumed the robot idle
