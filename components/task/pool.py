"""The task layer's pool and the changes every part of its core makes to it.

:class:`Pool` owns the core's state (held.py: :class:`~.held.Kept`, what the
journal saves; :class:`~.held.Seen`, what it has seen of the peers below; the
monitor; the phase, idle, solving or repairing; the outbox) and the layer's
settings, and has the few changes the requests, the states, the repair
(repair.py) and presence (presence.py) share: a task's state set, a task
dropped, the running subtask interrupted, a decision published, a solve
request built, a plan applied.  Each says what it did in the outbox.
"""

from __future__ import annotations

from opportune.components.domain.travel import TravelMap
from opportune.schemas.commands import InterruptSubtask
from opportune.schemas.decisions import Action, Decision, PolicyStep
from opportune.schemas.events import Event
from opportune.schemas.map import Map
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.solve import Scheduled, SolveOptions, SolveRequest
from opportune.schemas.state import FinishedSubtask, RobotState, RunningSubtask
from opportune.schemas.status import TaskState
from opportune.schemas.task import Subtask, Task

from .edits import relocated
from .held import ACTIVE, EXECUTED_KEPT, Held, Idle, Kept, Outbox, Phase, Seen
from .lateness import hardened, late_by_task, minutes_late
from .monitor import TIMEOUT_GRACE_S, Monitor
from .policy import Repair, Trial
from .quotas import NO_QUOTAS, Quotas

Times = dict[str, tuple[int | None, int | None]]  # task id -> (expected start, expected end)
# The reason of a task the schedule in force lacks while the scheduler finds none (core.py).
NOT_SCHEDULED = "not scheduled yet: "


class Pool:
    def __init__(
        self, building: Map, robot: str, options: SolveOptions, max_active: int, policy: type[Repair],
        quotas: Quotas = NO_QUOTAS,
    ) -> None:
        self.map = building
        self.robot = robot
        self.options = options
        self.max_active = max_active
        self.quotas = quotas  # per owner, per client (quotas.py)
        self.policy = policy  # the repair policy (repair.py)
        self.kept = Kept(schedule=Schedule(robot=robot))
        self.seen = Seen()
        self.monitor = Monitor()
        self.phase: Phase = Idle()
        self.out = Outbox()

    # -- what is there ----------------------------------------------------------
    def pending(self) -> list[Subtask]:
        """The subtasks of the active tasks not done yet."""
        done = self.kept.completed
        return [s for h in self.kept.tasks.values() if h.state in ACTIVE for s in h.task.subtasks
                if s.id not in done]  # fmt: skip

    def holding(self, subtask_id: str) -> Held | None:
        """The active task that has ``subtask_id``."""
        return next((h for h in self.kept.tasks.values() if h.state in ACTIVE
                     and any(s.id == subtask_id for s in h.task.subtasks)), None)  # fmt: skip

    def expected(self) -> Times:
        return {t: (h.expected_start_s, h.expected_end_s) for t, h in self.kept.tasks.items() if h.state in ACTIVE}

    def causes(self) -> list[Event]:
        """The events a decision taken now is caused by: those of the solve in
        flight (none when idle), then those waiting for the next one."""
        phase = self.phase
        asked = [] if isinstance(phase, Idle) else phase.causes
        return asked + phase.waiting.causes

    def flush(self) -> Outbox:
        """What the core said since the last step, for the peer to send."""
        out, self.out = self.out, Outbox()
        return out

    # -- changes ----------------------------------------------------------------
    def changed(self, note: str) -> None:
        """Something a new solve should know: one follows (the pool is published too)."""
        self.phase.waiting.due = True
        self.out.pool_changed = True
        self.out.notes.append(note)

    def set_state(self, held: Held, state: TaskState, now: int) -> None:
        if held.state != state:
            held.state, held.since_s = state, now
            self.out.pool_changed = True
        if state not in ACTIVE:
            self.monitor.unwatch(held.task.id)

    def swap(self, held: Held, task: Task) -> None:
        """``held`` is now ``task`` (redone, or a subtask moved): its old entries leave the plan."""
        old = {s.id for s in held.task.subtasks}
        held.task = task
        self.monitor.watch(task)
        self.set_entries([e for e in self.kept.schedule.entries if e.subtask_id not in old])

    def drop(
        self,
        held: Held,
        reason: str,
        now: int,
        step: PolicyStep = "",
        gains: dict[str, int] | None = None,
        events: list[Event] | None = None,
        tried: list[str] | None = None,
    ) -> None:
        # A task never scheduled is rejected (it could not be fitted in); one
        # that was, cancelled.
        action: Action = "reject" if held.state == "accepted" else "cancel"
        self.set_state(held, "cancelled", now)
        running = self.kept.running
        if running is not None and running.subtask.task_id == held.task.id:
            self.interrupt(reason, now, step)
        self.decide(action, reason, now, task_id=held.task.id, step=step, gains=gains, events=events,
                    tried=tried)  # fmt: skip
        self.set_entries([e for e in self.kept.schedule.entries if e.task_id != held.task.id])
        self.changed(f"cancelled {held.task.id}: {reason}")

    def interrupt(self, reason: str, now: int, step: PolicyStep = "") -> None:
        assert self.kept.running is not None
        sub = self.kept.running.subtask
        self.out.commands.append(InterruptSubtask(subtask_id=sub.id, t_s=now, reason=reason))
        self.kept.running = None  # the robot stops where it is; its next state says where
        self.seen.stopping = sub.id
        self.decide("interrupt", reason, now, task_id=sub.task_id, subtask_id=sub.id, step=step)

    def decide(
        self,
        action: Action,
        reason: str,
        now: int,
        task_id: str | None = None,
        subtask_id: str | None = None,
        step: PolicyStep = "",
        gains: dict[str, int] | None = None,
        request_id: str | None = None,
        events: list[Event] | None = None,
        tried: list[str] | None = None,
    ) -> None:
        """Publish a decision with its cause; the task's status says the same."""
        out = self.out
        cause = self.causes() if events is None else events
        out.decisions.append(
            Decision(
                t_s=now,
                action=action,
                task_id=task_id,
                subtask_id=subtask_id,
                reason=reason,
                step=step,
                events=cause,
                invariants=list(dict.fromkeys(e.parameter for e in cause)),
                gains=gains or {},
                request_id=request_id,
                tried=tried or [],
            )
        )
        what = " ".join(x for x in (action, task_id, subtask_id) if x)  # no stray space for a missing id
        out.notes.append(f"decision: {what}: {reason}")
        held = self.kept.tasks.get(task_id) if task_id else None
        if held is not None and held.reason != reason:
            held.reason = reason
            out.pool_changed = True

    def finished(self, sub: Subtask, done: FinishedSubtask, now: int) -> None:
        """The robot ended ``sub`` (done, failed or interrupted)."""
        kept = self.kept
        held = kept.tasks.get(sub.task_id)
        self.set_entries([e for e in kept.schedule.entries if e.subtask_id != sub.id])
        if done.outcome == "done":
            kept.completed[sub.id] = done.t_s
            kept.executed.append(
                ScheduledSubtask(
                    subtask_id=sub.id,
                    task_id=sub.task_id,
                    start_s=kept.started.pop(sub.id, done.t_s),
                    end_s=done.t_s,
                    start_location=sub.start_location,
                    end_location=sub.end_location,
                    priority=sub.priority,
                    late_s=max(0, done.t_s - sub.latest_end_s) if sub.late_cost_per_min else 0,
                )
            )
            del kept.executed[:-EXECUTED_KEPT]
            if (
                held is not None
                and held.state in ACTIVE
                and all(s.id in kept.completed for s in held.task.subtasks)
            ):
                self.set_state(held, "done", done.t_s)
                held.expected_end_s = done.t_s
                held.reason = _ended(held, kept.executed)  # what happened to it, and how it ended
            self.changed(f"{sub.id} done at {done.t_s}")
        elif done.outcome == "failed" and held is not None and held.state in ACTIVE:
            self.drop(held, f"subtask {sub.id} failed: {done.detail}", now, step="cannot_be_done")
        else:
            self.changed(f"{sub.id} {done.outcome}")

    # -- the schedule -------------------------------------------------------------
    def running_entry(self) -> ScheduledSubtask:
        running = self.kept.running
        assert running is not None
        sub = running.subtask
        late = max(0, running.expected_end_s - sub.latest_end_s) if sub.late_cost_per_min else 0
        return ScheduledSubtask(
            subtask_id=sub.id,
            task_id=sub.task_id,
            start_s=running.started_s,
            end_s=running.expected_end_s,
            start_location=sub.start_location,
            end_location=sub.end_location,
            priority=sub.priority,
            late_s=late,
        )

    def set_entries(self, entries: list[ScheduledSubtask]) -> None:
        schedule = self.kept.schedule
        self.kept.schedule = Schedule(robot=self.robot, computed_at_s=schedule.computed_at_s, entries=entries,
                                      objective=schedule.objective)  # fmt: skip
        self.out.pool_changed = True

    def apply(self, reply: Scheduled, now: int) -> None:
        """Take the plan of ``reply`` (what it holds of the pending subtasks)."""
        kept, out = self.kept, self.out
        pending = {s.id for s in self.pending()}
        running = kept.running
        running_id = running.subtask.id if running else None
        entries = [e for e in reply.entries if e.subtask_id in pending and e.subtask_id != running_id]
        kept.schedule = Schedule(
            robot=self.robot,
            computed_at_s=reply.now_s,
            entries=([self.running_entry()] if running else []) + entries,
            objective=reply.objective,
        )
        out.pool_changed = True  # the schedule is published (and saved) with the pool
        for held in kept.tasks.values():
            if held.state not in ACTIVE:
                continue
            mine = [e for e in entries if e.task_id == held.task.id]
            starts = [e.start_s for e in mine]
            ends = [e.end_s for e in mine]
            if running is not None and running.subtask.task_id == held.task.id:
                starts.append(running.started_s)
                ends.append(running.expected_end_s)
            if not ends:
                continue
            start = min(starts) if held.state != "running" else held.expected_start_s
            if (start, max(ends)) != (held.expected_start_s, held.expected_end_s):
                held.expected_start_s, held.expected_end_s = start, max(ends)
                out.pool_changed = True
            late = late_by_task(kept.schedule.entries).get(held.task.id, 0)
            if late != held.expected_late_s:
                held.expected_late_s = late
                out.pool_changed = True
            if held.state == "accepted":
                self.set_state(held, "scheduled", now)
                if held.reason.startswith(NOT_SCHEDULED):  # it is now
                    held.reason = ""
        out.notes.append(
            f"schedule {reply.request_id}: {reply.solution_type}, {len(entries)} entries, objective {reply.objective}"
        )

    def moved(self, before: Times, cause: str, now: int) -> None:
        """Each task whose expected times this reschedule moved is told so, in a
        few words: "moved by the repair of: <cause>".  A task the same repair
        decided about (cancelled, interrupted, redone, relocated, done late)
        keeps that decision's reason, its own; a task it did not move keeps
        what it had; a task over is never touched (it keeps how it ended)."""
        note = f"moved by the repair of: {cause}"
        own = {d.task_id for d in self.out.decisions if d.task_id is not None and d.t_s == now}
        # a task a specific event of this reschedule concerns was told what became of it then
        own |= {e.task_id for e in self.causes() if e.scope == "specific" and e.task_id is not None}
        for t, (start, end) in before.items():
            held = self.kept.tasks[t]
            if held.state not in ACTIVE or t in own or held.reason == note:
                continue
            # a move of less than the scheduler's time unit is rounding, not a move worth a note
            shifts = [abs(a - b) for a, b in ((held.expected_start_s, start), (held.expected_end_s, end))
                      if a is not None and b is not None]  # fmt: skip
            if max(shifts, default=0) >= self.options.time_unit_s:
                held.reason = note
                self.out.pool_changed = True

    # -- a solve ----------------------------------------------------------------
    def request(
        self,
        now: int,
        trial: Trial | None = None,
        hard: bool = False,
        *,
        tasks: dict[str, Held] | None = None,
        sent: bool = True,
    ) -> SolveRequest:
        """The solve of the pool as it is now (``trial``: changed as the repair tries).

        A request ``sent`` counts one more solve and, timing out the running
        subtask, expects its end later (the events it is for go with the
        phase it leads to: core.py, repair.py).  Not ``sent`` (a quote),
        nothing changes: ``tasks`` is the pool to solve instead of this one."""
        kept = self.kept
        state = self.seen.state
        assert state is not None
        number = kept.solves + 1
        if sent:
            kept.solves = number
        held = kept.tasks if tasks is None else tasks
        running = None
        if kept.running is not None and not (trial is not None and trial.interrupt):
            # Our own view of the running subtask: the robot's state may not show
            # it yet, and the scheduler must start the chain after it.
            robot_view = state.running
            expected = kept.running.expected_end_s
            if robot_view is not None and robot_view.subtask_id == kept.running.subtask.id:
                expected = robot_view.expected_end_s
            if now > kept.running.expected_end_s + TIMEOUT_GRACE_S:
                # Timed out (the monitor's grace passed): it ends no sooner than
                # the robot can still get it done from where it is; the chain
                # after it moves.  Within the grace a few seconds' delay moves
                # nothing (the robot's own view of its end is used).
                expected = max(expected, now + self.remaining_s(kept.running.subtask, state.location))
                if sent:
                    kept.running.expected_end_s = expected
            running = RunningSubtask(
                subtask_id=kept.running.subtask.id,
                started_at_s=kept.running.started_s,
                expected_end_s=max(now, expected),
                end_location=kept.running.subtask.end_location,
            )
        # Every subtask of the active tasks; the done ones come with their end
        # times (a dependent's cool-down counts from there).
        dropped = set(trial.cancel) if trial else set()
        subtasks = [
            s for h in held.values() if h.state in ACTIVE and h.task.id not in dropped for s in h.task.subtasks
        ]
        if trial is not None and trial.relocate is not None:
            # the subtask where its person is now (a new id, as the repair will name it)
            moving = self.holding(trial.relocate[0])
            if moving is not None:
                moved, _ = relocated(moving.task, *trial.relocate)
                subtasks = [s for s in subtasks if s.task_id != moving.task.id] + list(moved.subtasks)
        if hard:  # what the repair would face without soft windows (lateness.py)
            subtasks = hardened(subtasks)
        redo = trial.redo_task if trial else None
        completed = {
            s.id: kept.completed[s.id] for s in subtasks if s.id in kept.completed and s.task_id != redo
        }
        return SolveRequest(
            request_id=f"{self.robot}-solve-{number}",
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
                running=running,  # (not what it finished last: the scheduler plans from here)
            ),
            now_s=now,
            completed=completed,
            # the previous order, a start for the new one (a reschedule is mostly the same chain)
            hint=[e.subtask_id for e in kept.schedule.entries],
            options=self.options,
        )

    def remaining_s(self, sub: Subtask, here: str) -> int:
        """What a late subtask may still need from ``here``: to its start, the
        operation, to its end (the operation counted again if it was done:
        the robot's state does not say)."""
        assert self.seen.state is not None
        travel = TravelMap(self.map, [(p.a, p.b) for p in self.seen.state.blocked_paths])
        if here == sub.end_location and here != sub.start_location:
            return 0
        to_start = travel.d(here, sub.start_location) or 0
        inner = travel.d(sub.start_location, sub.end_location) or 0
        return to_start + sub.operation_s + inner



def _ended(held: Held, executed: list[ScheduledSubtask]) -> str:
    """A done task's reason: what it was last told (its own), and how late it ended
    past a soft window's end (its status no longer says "expected ... late")."""
    late = max((e.late_s for e in executed if e.task_id == held.task.id), default=0)
    if not late:
        return held.reason
    ended = f"done {minutes_late(late)} min late"
    return f"{held.reason}; {ended}" if held.reason else ended
