"""Tasks as users ask for them, and the subtasks the robot executes.

A :class:`Subtask` carries every attribute of the slides' table: type, owner,
start and end location, earliest start ``w_min``, latest end ``w_max``, target
person, object, priority ``p``, operation time ``o``, cool-down ``c``, the
subtask it depends on, and the opportunities and failures that concern it.
"""

from __future__ import annotations

from typing import Annotated

from .common import FEW, SOME, LateCost, Name, PositiveSeconds, Priority, Seconds, Text, Wire


class TaskRequest(Wire, frozen=True, kw_only=True, omit_defaults=True):
    """What a person or a program asks for: a catalog type and its parameters.

    ``params`` are the catalog type's own parameters (a person, a room, an
    object); the catalog says which each type needs.  ``priority`` falls back
    to the type's default when omitted.

    Soft window (opt-in): with ``late_cost_per_min`` the latest end may be
    passed, each minute late costing that much per unit of priority (the
    type's own soft window when omitted), up to ``latest_end_hard_s`` if
    given.  A hot drink's cool-down stays hard.

    Service window (optional): ``earliest_service_s`` and ``latest_service_s``
    bound when the robot begins the operation at the task's serving subtask
    (the catalog marks it ``serves``; else its last subtask: the hand-over,
    the drop, the message), "at reception, not before 10:00": the robot may
    arrive early and waits there.  The task's other subtasks keep the window
    above only.  They become the serving subtask's ``Subtask`` fields of the
    same names.

    A field at its default is left out on the wire, so that a request with no
    service window reads in a 0.2.0 peer, which refuses a field it does not
    know (tests/integration/test_versions.py); a reader takes a missing field
    as its default.
    """

    type: Name
    owner: Name
    earliest_start_s: Seconds = 0
    latest_end_s: Seconds
    priority: Priority | None = None
    params: Annotated[dict[Name, Name], FEW] = {}
    note: Text = ""
    late_cost_per_min: LateCost | None = None
    latest_end_hard_s: Seconds | None = None
    earliest_service_s: Seconds | None = None
    latest_service_s: Seconds | None = None


class Subtask(Wire, frozen=True, kw_only=True, omit_defaults=True):
    """One step the robot executes, with every attribute the MIP needs.

    ``start_location``/``end_location`` are ``l^s``/``l^e``; the subtask's own
    travel ``d(l^s, l^e)`` happens inside it (an escort walks from one to the
    other).  ``depends_on`` names a subtask that must end before this one
    starts; ``cooldown_s`` bounds the time from that subtask's end to this
    one's end (the coffee reaches Alice within 6 minutes of being made).

    ``late_cost_per_min`` makes ``latest_end_s`` soft: it may be passed at
    that cost per minute late and per unit of priority, never past
    ``latest_end_hard_s`` when that is given.  None (the default): the latest
    end is hard, as in the slides.  The cool-down is hard either way.

    ``earliest_service_s`` and ``latest_service_s`` are a window on the
    service start, the moment the robot, arrived at ``start_location``,
    begins its operation there ("at reception, not before 10:00"; a TSPTW
    customer's ready time and due date).  The window above bounds when the
    robot sets off and when it is done; this one only when it serves: it may
    arrive early and wait.  None (the default): no bound beyond the window.

    A field at its default is left out on the wire, so that a subtask with no service
    window (or none of the later fields) reads in a 0.2.0 peer, which refuses a field it
    does not know (tests/integration/test_versions.py).
    """

    id: Name
    task_id: Name
    type: Name
    owner: Name
    start_location: Name
    end_location: Name
    earliest_start_s: Seconds
    latest_end_s: Seconds
    priority: Priority
    operation_s: PositiveSeconds
    person: Name | None = None
    object: Name | None = None
    cooldown_s: PositiveSeconds | None = None
    depends_on: Name | None = None
    opportunities: Annotated[list[Name], FEW] = []
    failures: Annotated[list[Name], FEW] = []
    late_cost_per_min: LateCost | None = None
    latest_end_hard_s: Seconds | None = None
    earliest_service_s: Seconds | None = None
    latest_service_s: Seconds | None = None


class Task(Wire, frozen=True, kw_only=True, omit_defaults=True):
    """An accepted request and its decomposition into subtasks.

    ``request_id`` is the submit's id (the hand-off's, :class:`~.requests.Submit`): the task
    layer's journal keeps it, so a retry of the same id finds this task even after a
    restart.  ``client`` is who submitted it (the quotas count it).  Both are left out when
    None (an older peer reads the task as before; a 0.2.0 journal's rows have neither)."""

    id: Name
    request: TaskRequest
    subtasks: Annotated[list[Subtask], SOME]
    accepted_at_s: Seconds = 0
    request_id: Name | None = None
    client: Name | None = None
