"""Task statuses as users see them, and the requests refused before any pool held them."""

from __future__ import annotations

from typing import Annotated, Literal

from .common import MANY, Error, Name, Seconds, Text, Wire
from .task import TaskRequest

TaskState = Literal["accepted", "scheduled", "running", "done", "cancelled", "rejected"]


class TaskStatus(Wire, frozen=True, kw_only=True, omit_defaults=True):
    """A task's status as it changes.  Fields at their default are left out of the JSON (so a
    status an older client reads carries no field it does not know, but a rejected one's
    request and errors)."""

    task_id: Name
    state: TaskState
    t_s: Seconds
    expected_start_s: Seconds | None = None
    expected_end_s: Seconds | None = None
    expected_late_s: Seconds = 0  # past its latest end (a soft window); 0: on time
    reason: Text = ""
    # A rejected request, kept whole: what it asked for (its type, owner, window, parameters as
    # asked) and every fault found, each with its code and place.  None and [] on other states:
    # an accepted task's request is in the pool.
    request: TaskRequest | None = None
    errors: Annotated[list[Error], MANY] = []


class RejectedRequest(Wire, frozen=True, kw_only=True):
    """A request the user layer (or a fleet) refused: no pool holds it, so this is where it is kept.

    ``task_id`` is the id its rejected status was published under (None when none could be:
    an id no key can carry); ``errors`` every fault, each with its code and its place in the
    request (``request.params``), or the task layer's refusal (``pool_full``)."""

    task_id: Name | None = None
    t_s: Seconds  # when it was refused, mission time
    request: TaskRequest
    errors: Annotated[list[Error], MANY]
