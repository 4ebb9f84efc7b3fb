"""Changes of a task the repair makes: redo it, move a subtask to a person.

Pure functions of a :class:`Task`; the task layer swaps the result in.
"""

from __future__ import annotations

import re

import msgspec

from opportune.schemas.task import Subtask, Task

_REDO = re.compile(r"^(.*)\.redo(\d+)$")


def redo_id(subtask_id: str) -> str:
    """The id of a subtask done again: ``t1.make`` -> ``t1.make.redo1`` -> ``t1.make.redo2``.

    A new id, so the executed trace keeps both runs apart (the first coffee
    was made; the second one too) and the scheduler never mistakes one for
    the other."""
    m = _REDO.match(subtask_id)
    if m:
        return f"{m.group(1)}.redo{int(m.group(2)) + 1}"
    return f"{subtask_id}.redo1"


def redone(task: Task, only: set[str] | None = None) -> tuple[Task, dict[str, str]]:
    """The task with its subtasks (those in ``only``, default all) renamed to
    be done again, and the renaming old id -> new id."""
    renamed = {s.id: redo_id(s.id) for s in task.subtasks if only is None or s.id in only}
    subtasks = [
        msgspec.structs.replace(
            s,
            id=renamed.get(s.id, s.id),
            depends_on=renamed.get(s.depends_on, s.depends_on) if s.depends_on else None,
        )
        for s in task.subtasks
    ]
    return msgspec.structs.replace(task, subtasks=subtasks), renamed


def relocated(task: Task, subtask_id: str, location: str) -> tuple[Task, Subtask]:
    """The task with one subtask moved to ``location`` (start and end): the
    person it serves was met there.  The subtask gets a new id (it is a new
    piece of work; an interrupted run of the old one is not mistaken for it)."""
    new_id = redo_id(subtask_id)
    subtasks: list[Subtask] = []
    moved: Subtask | None = None
    for s in task.subtasks:
        if s.id == subtask_id:
            moved = msgspec.structs.replace(s, id=new_id, start_location=location, end_location=location)
            subtasks.append(moved)
        elif s.depends_on == subtask_id:
            subtasks.append(msgspec.structs.replace(s, depends_on=new_id))
        else:
            subtasks.append(s)
    assert moved is not None, f"{subtask_id} is not a subtask of {task.id}"
    return msgspec.structs.replace(task, subtasks=subtasks), moved


def min_duration_s(task: Task, done: set[str]) -> int:
    """A lower bound of the time the task's subtasks still need (operations only)."""
    return sum(s.operation_s for s in task.subtasks if s.id not in done)
