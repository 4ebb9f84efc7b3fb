"""What the task layer holds: what a restart keeps, what it forgets, and the phase it is in.

- :class:`Kept`, the durable state: the pool (every task as a :class:`Held`),
  the subtasks done and executed, the one running, the schedule in force, the
  solve count.  The journal saves this value (a row per task, a row of the
  rest) and a restarted task layer decodes it back: resuming is decoding.
- :class:`Seen`, what the task layer has seen of the peers below it: the
  robot's last state, the subtask it has just interrupted, whether the robot
  shows the dispatched one, whether the scheduler and the subtask layer are
  there.  A restart forgets it (the next states and tokens say it again).
- The phase, one of three values (a restart forgets it too; the journal's
  schedule is solved again):

  - :class:`Idle`: no solve in flight;
  - :class:`Solving`: a plain reschedule in flight, and the events it was
    asked for;
  - :class:`Repairing`: the scheduler found no plan and the repair policy's
    search is under way: the search, the trial in flight, the replies of the
    trials so far, the plan with a task late it weighs (a soft window), the
    events it repairs.

  Each holds :class:`Waiting`, what changed since the last solve was asked
  for: whether one more is due, and the events waiting for it.  A phase is
  left only by the transitions of core.py (an idle core asks for a solve; a
  reschedule's reply is taken, or starts a repair) and repair.py (a trial's
  reply leads to the next trial or settles the repair); each returns the phase
  that follows and says what it did in the :class:`Outbox` that ``step``
  returns.

:class:`~.pool.Pool` owns the kept value, what it has seen, the monitor, the
phase and the outbox; the core (core.py), the repair (repair.py) and presence
(presence.py) work on it.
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
class Seen:
    """What the task layer has seen of the robot and the scheduler (a restart forgets it)."""

    state: RobotState | None = None  # the robot's last generalized state
    # The subtask this layer has just interrupted, until a state no longer
    # shows it running: the robot takes commands in order, so the next one
    # may follow at once (waiting for the robot to say it stopped would
    # start the next subtask a state late, and the plan made for it now
    # would be a state behind from its first subtask on).
    stopping: str | None = None
    unacknowledged: int = 0  # robot states since the dispatch that show neither it running nor it finished
    # The peers the task layer depends on, from their liveliness tokens (presence.py).
    scheduler_present: bool = True
    robot_present: bool = True
    state_stale: bool = False  # the subtask layer is back and has not said where the robot is yet
    # The task a repair's interruption stopped and the tasks it made room for, and when:
    # the next repair cancels them only once every other task was tried (policy.py, ``protected``).
    interrupted_for: tuple[str, ...] = ()
    interrupted_at_s: int = 0


@dataclass
class Waiting:
    """What changed since the last solve was asked for."""

    due: bool = False  # something a new solve should know: one follows
    causes: list[Event] = field(default_factory=list)  # events waiting for their reschedule


@dataclass
class Idle:
    """No solve in flight: one is asked for when something is due."""

    waiting: Waiting = field(default_factory=Waiting)


@dataclass
class Solving:
    """A plain reschedule in flight."""

    request_id: str
    causes: list[Event]  # the events it was asked for (its decisions name them)
    waiting: Waiting = field(default_factory=Waiting)


@dataclass
class Repairing:
    """No plan held every task: the repair policy's search, one solve a trial."""

    search: Repair
    trial: Trial  # the trial the solve in flight is for
    request_id: str
    causes: list[Event]  # the events the repair is for
    moved_by: str  # the cause in a few words: what a task the repair only moves is told
    replies: dict[Trial, SolveReply] = field(default_factory=dict)  # each trial solved so far
    # A plan that makes a task late (a soft window), while the repair weighs it against
    # what hard windows would cancel; then every trial is solved with every window hard.
    soft_plan: Scheduled | None = None
    waiting: Waiting = field(default_factory=Waiting)


Phase = Idle | Solving | Repairing
