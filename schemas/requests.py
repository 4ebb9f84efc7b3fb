"""The user layer's service: submit or cancel a task, and the answer."""

from __future__ import annotations

from typing import Annotated

from .common import MANY, Error, Name, Text, Wire
from .pool import Snapshot
from .solve import SolveRequest
from .status import RejectedRequest
from .task import Task, TaskRequest


class Submit(Wire, frozen=True, kw_only=True, tag="submit", omit_defaults=True):
    """A task asked for.  ``request_id`` makes a retry safe: a submit with an id already
    answered gets that first answer again and creates nothing (the id is the client's to make
    unique, a UUID; the same id with another request is refused, ``reused_request_id``).
    ``client`` is who submits (a certificate's common name, the dashboard's caller), for the
    per-client quota.  ``client_request_id``: a fleet's hand-off carries the request id its
    client gave the fleet, which the robot's task keeps, so a restarted fleet answers a retry
    of it with the first task.  Each is left out when None, so an older peer reads a submit
    without them."""

    request: TaskRequest
    request_id: Name | None = None
    client: Name | None = None
    client_request_id: Name | None = None


class Cancel(Wire, frozen=True, kw_only=True, tag="cancel"):
    task_id: Name
    reason: Text = ""


class GetHistory(Wire, frozen=True, kw_only=True, tag="history"):
    """What the user layer (or a fleet) keeps of the requests no pool holds: each one it
    rejected, whole (``History``).  Changes nothing, and is not recorded."""


UserRequest = Submit | Cancel | GetHistory


class Accepted(Wire, frozen=True, kw_only=True, tag="accepted", omit_defaults=True):
    task_id: Name
    robot: Name | None = None  # the robot a fleet layer gave the task to (docs/fleet.md); left out if None


class Rejected(Wire, frozen=True, kw_only=True, tag="rejected", omit_defaults=True):
    errors: Annotated[list[Error], MANY]
    # The id the rejected task's status was published under (data/status/<id>),
    # so a client can tell which status is its own; None when no status was
    # published (a request that did not decode, or had no id to give).
    task_id: Name | None = None


class History(Wire, frozen=True, kw_only=True, tag="history"):
    """The requests the user layer rejected, the oldest first (the most recent ones it keeps)."""

    rejected: Annotated[list[RejectedRequest], MANY] = []


UserReply = Accepted | Rejected | History


# -- the task layer's service (srv/tasks): the user layer hands tasks down ----
# A task is accepted only once the task layer holds it, so an accepted task
# never lives only in the user layer's memory.


class AddTask(Wire, frozen=True, kw_only=True, tag="add"):
    task: Task


class GetSnapshot(Wire, frozen=True, kw_only=True, tag="snapshot"):
    pass


# A fleet layer prices a task on this robot (docs/fleet.md): the task layer
# answers with the solve it would send now without the task and the one with
# it, and changes nothing; the fleet has both solved and compares objectives.


class GetQuote(Wire, frozen=True, kw_only=True, tag="quote"):
    task: Task


class Quote(Wire, frozen=True, kw_only=True, tag="quote"):
    without: SolveRequest
    with_task: SolveRequest


TaskLayerRequest = AddTask | Cancel | GetSnapshot | GetQuote
TaskLayerReply = Accepted | Rejected | Snapshot | Quote
