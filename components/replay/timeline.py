"""Pure: a recording read as a schedule's history, for the Gantt chart.

- the plan: every published :class:`Schedule`, each subtask's planned interval
  in it (a subtask keeps a list: one interval per schedule that moved it);
- the execution: what the robot really did, from its states (``running`` with
  its start, ``finished`` with its end and outcome);
- the reschedules: each schedule whose order differs from the one before
  (not merely the old order minus what started), with its cause where the
  recording shows one just before it: a task accepted or cancelled, a world
  change, a subtask interrupted or failed, or the monitor's decision.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec

from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.pool import TaskPool
from opportune.schemas.schedule import Schedule
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus
from opportune.schemas.world import WorldChange

from .reading import Recording


@dataclass
class Row:
    subtask_id: str
    task_id: str
    plans: list[tuple[int, int]] = field(default_factory=list)  # (start, end) per schedule that moved it
    executed: list[tuple[float, float, str]] = field(default_factory=list)  # (start, end, outcome)
    running_since: float | None = None


@dataclass(frozen=True)
class Reschedule:
    t_s: float
    cause: str


@dataclass
class Timeline:
    rows: dict[str, Row] = field(default_factory=dict)  # subtask id -> row, in first-planned order
    reschedules: list[Reschedule] = field(default_factory=list)
    schedules: int = 0
    end_s: float = 0.0
    outcomes: dict[str, str] = field(default_factory=dict)  # task id -> its last state in the pool
    windows: dict[str, tuple[int, int]] = field(default_factory=dict)  # task id -> (earliest start, latest end)
    owners: dict[str, str] = field(default_factory=dict)  # task id -> who asked

    def tasks(self) -> list[str]:
        return list(dict.fromkeys(r.task_id for r in self.rows.values()))


def world_text(change: object) -> str:
    fields = {k: getattr(change, k) for k in change.__struct_fields__ if k != "t_s"}  # type: ignore[attr-defined]
    return f"{type(change).__name__} " + " ".join(str(v) for v in fields.values())


class ScheduleChanges:
    """Pure: which new schedules are reschedules, and what likely caused each.

    A schedule is a reschedule when its order is not merely the last order less
    what has started since; its cause is what was noted since the last one
    (the last three different causes).  The Gantt chart and the dashboard share it."""

    def __init__(self) -> None:
        self.order: list[str] = []
        self.causes: list[str] = []

    KEPT = 64  # causes noted with no reschedule since are the last ones only (a robot idle for days)

    def note(self, cause: str) -> None:
        if cause:
            self.causes.append(cause)
            if len(self.causes) > 2 * self.KEPT:
                del self.causes[: -self.KEPT]

    def schedule(self, schedule: Schedule) -> str | None:
        """The cause when ``schedule`` is a reschedule ("" if none was noted), else None."""
        new = [e.subtask_id for e in schedule.entries]
        changed = bool(new) and new != self.order[len(self.order) - len(new) :]
        self.order = new
        if not changed:
            return None
        unique = list(dict.fromkeys(self.causes))[-3:]
        self.causes = []
        return ", ".join(unique)


def pool_causes(known: dict[str, str], pool: TaskPool) -> list[str]:
    """The tasks a pool adds or cancels since ``known`` (task id -> state), which it updates."""
    causes = []
    for p in pool.tasks:
        before = known.get(p.task.id)
        if before is None:
            causes.append(f"{p.task.id} added")
        elif p.state == "cancelled" and before != "cancelled":
            causes.append(f"{p.task.id} cancelled")
        known[p.task.id] = p.state
    return causes


def stopped_cause(state: RobotState) -> str:
    """A subtask that stopped short (interrupted, failed), as a cause."""
    f = state.finished
    return f"{f.subtask_id} {f.outcome}" if f is not None and f.outcome != "done" else ""


def timeline(recording: Recording) -> Timeline:
    tl = Timeline()
    changes = ScheduleChanges()
    known: dict[str, str] = {}  # task id -> its state in the last pool
    for m in recording.messages:
        t = recording.mission_s(m.log_time_ns)
        tl.end_s = max(tl.end_s, t)
        topic = m.topic
        try:
            if topic.endswith("/data/schedule"):
                sched = decode(m.data, Schedule)
                tl.schedules += 1
                for e in sched.entries:
                    row = tl.rows.setdefault(e.subtask_id, Row(e.subtask_id, e.task_id))
                    if not row.plans or row.plans[-1] != (e.start_s, e.end_s):
                        row.plans.append((e.start_s, e.end_s))
                cause = changes.schedule(sched)
                if cause is not None:
                    tl.reschedules.append(Reschedule(t, cause))  # when the robot got it
            elif topic.endswith("/data/state"):
                changes.note(_state(tl, decode(m.data, RobotState)))
            elif topic.endswith("/data/pool"):
                # the pool comes before the user layer's status: a task is first seen here
                pool = decode(m.data, TaskPool)
                for cause in pool_causes(known, pool):
                    changes.note(cause)
                for p in pool.tasks:
                    tl.outcomes[p.task.id] = p.state
                    tl.windows[p.task.id] = (p.task.request.earliest_start_s, p.task.request.latest_end_s)
                    tl.owners[p.task.id] = p.task.request.owner
            elif "/data/status/" in topic:
                s = decode(m.data, TaskStatus)
                if s.state == "accepted":
                    changes.note(f"{s.task_id} added")
                elif s.state == "cancelled":
                    changes.note(f"{s.task_id} cancelled")
            elif topic.endswith("/data/world"):
                changes.note(world_text(decode(m.data, WorldChange)))
            elif topic.endswith("/data/decisions"):
                d = msgspec.json.decode(m.data)
                if isinstance(d, dict) and (d.get("cause") or d.get("reason")):
                    changes.note(str(d.get("cause") or d.get("reason")))
        except (DecodeError, msgspec.DecodeError):
            continue
    for row in tl.rows.values():  # still running when the recording ends
        if row.running_since is not None:
            row.executed.append((row.running_since, tl.end_s, "running"))
    return tl


def _state(tl: Timeline, state: RobotState) -> str:
    """Follow the robot's execution; a cause when a subtask stopped short."""
    r, f = state.running, state.finished
    if r is not None:
        row = tl.rows.get(r.subtask_id)
        if (
            row is not None
            and row.running_since is None
            and not any(abs(s - r.started_at_s) < 1e-6 for s, _, _ in row.executed)
        ):
            row.running_since = float(r.started_at_s)
    if f is not None:
        row = tl.rows.get(f.subtask_id)
        if row is not None and row.running_since is not None:
            row.executed.append((row.running_since, float(f.t_s), f.outcome))
            row.running_since = None
            if f.outcome != "done":
                return f"{f.subtask_id} {f.outcome}"
    return ""
