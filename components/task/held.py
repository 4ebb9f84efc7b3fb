"""What the task layer holds, as two values: what a restart keeps and what it forgets.

- :class:`Kept`, the durable state: the pool (every task as a :class:`Held`),
  the subtasks done and executed, the one running, the schedule in force, the
  solve count.  The journal saves this value (a row per task, a row of the
  rest) and a restarted task layer decodes it back: resuming is decoding.
- :class:`Working`, what a restart forgets: the robot's last state, the solve
  in flight, the events waiting for their reschedule, the repair under way,
  the peers' presence, the monitor's last values, and the :class:`Outbox` each
  step fills for the peer to send.

:class:`~.pool.Pool` owns one of each; the core (core.py), the repair
(repair.py) and presence (presence.py) work on it.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import msgspec

from opportune.schemas.commands import SubtaskCommand
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Event
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.solve import Scheduled, SolveReply, SolveRequest
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskState
from opportune.schemas.task import Subtask, Task

from .monitor import Monitor
from .policy import Repair, Trial

ACTIVE: frozenset[TaskState] = frozenset({"accepted", "scheduled", "running"})
EXECUTED_KEPT = 500  # the pool message keeps this many executed subtasks

# After this many robot states that do not show the dispatched subtask, the
# command is taken as lost and sent again (the robot ignores a repeated start).
RESEND_AFTER_STATES = 5


class Held(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """A task in the pool.  Its fields are the wire's ``PooledTask``'s, in the same
    order: a journal row of a task reads as either."""

    task: Task
    state: TaskState
    since_s: int = 0  # when it entered ``state``
    expected_start_s: int | None = None
    expected_end_s: int | None = None
    expected_late_s: int = 0  # past its latest end in the plan in force (a soft window)
    reason: str = ""


class Dispatched(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """The subtask commanded down and not yet finished."""

    subtask: Subtask
    started_s: int
    expected_end_s: int


class Kept(msgspec.Struct, kw_only=True, forbid_unknown_fields=True, omit_defaults=True):
    """The task layer's durable state: what the journal saves and a restart decodes."""

    tasks: dict[str, Held] = {}  # task id -> the task, in the order they entered the pool
    completed: dict[str, int] = {}  # subtask id -> its end time
    executed: list[ScheduledSubtask] = []
    running: Dispatched | None = None
    started: dict[str, int] = {}  # subtask id -> when it was dispatched
    schedule: Schedule = Schedule()
    solves: int = 0  # solve requests sent so far: their ids stay unique across a restart
    orphan: Subtask | None = None  # the subtask that ran when the subtask layer went away

    def copy(self) -> Kept:
        """A value of its own: what the core changes later does not reach it (the
        containers and the mutable entries are copied; the frozen wire values in
        them are shared, as nothing changes them)."""
        return msgspec.structs.replace(self, **{name: _own(getattr(self, name)) for name in self.__struct_fields__})


def _own(value: object) -> object:
    if isinstance(value, dict):
        return {k: _own(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_own(v) for v in value]
    if isinstance(value, Held | Dispatched):
        return copy.copy(value)  # their fields are frozen values or numbers
    return value


@dataclass
class Outbox:
    solve: SolveRequest | None = None
    commands: list[SubtaskCommand] = field(default_factory=list)
    pool_changed: bool = False
    notes: list[str] = field(default_factory=list)  # what happened, for the log
    events: list[Event] = field(default_factory=list)  # for data/events
    decisions: list[Decision] = field(default_factory=list)  # for data/decisions


@dataclass
class Working:
    """What the task layer knows that a restart forgets."""

    state: RobotState | None = None  # the robot's last generalized state
    # The subtask this layer has just interrupted, until a state no longer
    # shows it running: the robot takes commands in order, so the next one
    # may follow at once (waiting for the robot to say it stopped would
    # start the next subtask a state late, and the plan made for it now
    # would be a state behind from its first subtask on).
    stopping: str | None = None
    unacknowledged: int = 0  # robot states since the dispatch that show neither it running nor it finished
    in_flight: str | None = None  # request id of the solve under way
    dirty: bool = False  # something changed since the solve in force was asked for
    causes: list[Event] = field(default_factory=list)  # events since the last solve was sent
    asked_for: list[Event] = field(default_factory=list)  # the causes of the solve in flight
    # the repair under way (repair.py): its search, the trial the solve in flight is for,
    # the replies of its trials so far
    repair: Repair | None = None
    trial: Trial | None = None
    trial_replies: dict[Trial, SolveReply] = field(default_factory=dict)
    # A plan that makes a task late (a soft window), while the repair weighs it against
    # what hard windows would cancel; its trials are solved with every window hard.
    soft_plan: Scheduled | None = None
    # The peers the task layer depends on, from their liveliness tokens (presence.py).
    scheduler_present: bool = True
    robot_present: bool = True
    state_stale: bool = False  # the subtask layer is back and has not said where the robot is yet
    monitor: Monitor = field(default_factory=Monitor)
    out: Outbox = field(default_factory=Outbox)
