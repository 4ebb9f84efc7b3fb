"""The task layer's pool as it reports it upward, and its snapshot service.

The pool is the task layer's generalized state for the user layer: every task
it holds, what became of it, when it is expected to start and end, and the
subtasks the robot has executed (with their real times).
"""

from __future__ import annotations

from typing import Annotated

from .common import MANY, Name, Seconds, Text, Wire
from .schedule import Schedule, ScheduledSubtask
from .state import RobotState
from .status import RejectedRequest, TaskState
from .task import Task


class PooledTask(Wire, frozen=True, kw_only=True):
    task: Task
    state: TaskState
    since_s: Seconds = 0  # when it entered ``state``
    expected_start_s: Seconds | None = None
    expected_end_s: Seconds | None = None
    # how far past its latest end it is expected to end (a soft window, docs/pool-format.md); 0: on time
    expected_late_s: Seconds = 0
    reason: Text = ""  # why it was cancelled


class TaskPool(Wire, frozen=True, kw_only=True):
    robot: Name = "robot"
    t_s: Seconds = 0
    tasks: Annotated[list[PooledTask], MANY] = []
    # Subtasks executed so far, in order, with the times they really started
    # (the robot set off) and ended.
    executed: Annotated[list[ScheduledSubtask], MANY] = []


class Snapshot(Wire, frozen=True, kw_only=True, omit_defaults=True, tag="snapshot"):
    """What ``opportune status`` shows: the pool, the schedule and the robot, and the requests
    refused before the pool held them.

    ``rejected`` is the user layer's history (asked on ``srv/user``, :class:`GetHistory`): a
    task layer leaves it empty (it never sees them), a fleet's snapshot holds its own, and
    ``opportune status`` fills it in from the robot's user layer."""

    pool: TaskPool
    schedule: Schedule
    state: RobotState | None = None
    rejected: Annotated[list[RejectedRequest], MANY] = []
