"""The scheduler's service: a solve request and its typed reply.

Solution types follow the slides: proven optimal; suboptimal (minimum gap
reached, or time limit with a solution); not found (proven infeasible, or
time limit with none); check failed.  A solver error is an outcome too.

The reply is one type per outcome (:data:`SolveReply`, a union tagged by
``solution_type``), each with the fields its outcome has: a schedule and its
objective only where there is one (:class:`Scheduled`), errors only where
something failed::

    match reply:
        case Optimal() | Suboptimal():  ... reply.entries, reply.objective
        case NotFound():                ... no schedule (Infeasible, NoSolutionInTime)
        case CheckFailed(errors=errors) | SolverError(errors=errors): ...
"""

from __future__ import annotations

import warnings
from typing import Annotated, Literal, get_args

import msgspec

from .codec import DecodeError, decode, legacy
from .common import MANY, Error, Name, Seconds, Text, Wire
from .map import Map
from .schedule import ScheduledSubtask
from .state import RobotState
from .task import Subtask

SolutionType = Literal[
    "optimal",  # proven optimal
    "gap_reached",  # suboptimal: the gap tolerance was reached
    "time_limit_feasible",  # suboptimal: time limit, with a solution
    "infeasible",  # not found: proven infeasible
    "time_limit_no_solution",  # not found: time limit, with none
    "check_failed",  # a check before solving failed
    "solver_error",  # the solver itself failed
]

# Which of the slides' families each solution type belongs to: deprecated, the families are
# the reply's base types now (Scheduled, Suboptimal, NotFound); read through __getattr__ below.
_FAMILY: dict[str, str] = {
    "optimal": "optimal",
    "gap_reached": "suboptimal",
    "time_limit_feasible": "suboptimal",
    "infeasible": "not_found",
    "time_limit_no_solution": "not_found",
    "check_failed": "check_failed",
    "solver_error": "error",
}


def __getattr__(name: str) -> object:
    if name == "FAMILY":
        warnings.warn("opportune.schemas.solve.FAMILY is deprecated (removed in 0.4): the reply's type is its "
                      "outcome; match on Scheduled, Suboptimal or NotFound", DeprecationWarning, stacklevel=2)  # fmt: skip
        return _FAMILY
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


ModelName = Literal["opportune", "paper"]


class SolveOptions(Wire, frozen=True, kw_only=True):
    """How to solve.

    ``time_unit_s`` is the scheduler's time step: every time is rounded to it
    (windows inwards, durations upwards), so a schedule valid in units is
    valid in seconds.  ``transition_s`` is the time between the end of one
    subtask and the start of the next; 0 reads the slides' strict ``<`` as
    "not before" (see docs/model.md), one unit reads it literally.
    """

    time_limit_s: Annotated[float, msgspec.Meta(gt=0, le=3600)] = 10.0
    gap: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.0
    time_unit_s: Annotated[int, msgspec.Meta(ge=1, le=3600)] = 60
    transition_s: Annotated[int, msgspec.Meta(ge=0, le=3600)] = 0
    model: ModelName = "opportune"
    # Opportune's formulation runs an exact search over orders before the MIP;
    # 0 skips it (the MIP alone).  Otherwise the budgets adapt (docs/model.md)
    # and the search gets at least this share of the time left when the MIP follows.
    search_share: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.3
    threads: Annotated[int, msgspec.Meta(ge=1, le=64)] = 1
    warm_start: bool = True


class SolveRequest(Wire, frozen=True, kw_only=True):
    request_id: Name = "solve"
    map: Map
    subtasks: Annotated[list[Subtask], MANY]
    state: RobotState
    now_s: Seconds
    completed: Annotated[dict[Name, Seconds], MANY] = {}  # subtasks already done -> their end time
    hint: Annotated[list[Name], MANY] = []  # the previous schedule's order: a start for the new one
    options: SolveOptions = SolveOptions()


class _Reply(Wire, frozen=True, kw_only=True, tag_field="solution_type"):
    """What every reply says, whatever its outcome: its times and what settled it.

    The outcome is the reply's type (a tagged union on ``solution_type``, the
    field's name and values on the wire as before): match on the type, never on
    the string.  ``solution_type`` remains readable, for reports."""

    request_id: Name = "solve"
    detail: Text = ""
    solve_time_s: float = 0.0  # time in the solver
    build_time_s: float = 0.0  # time building the model
    time_unit_s: int = 60
    now_s: Seconds = 0
    method: Name = "mip"  # what settled it: checks, preprocess, search, mip, limits, deadline

    @property
    def solution_type(self) -> SolutionType:
        """The outcome's name on the wire (a label for reports and logs)."""
        tag: SolutionType = self.__struct_config__.tag  # type: ignore[assignment]
        return tag


class Scheduled(_Reply, frozen=True, kw_only=True, omit_defaults=True):
    """A schedule: proven optimal or suboptimal, its entries in order."""

    objective: int  # sum p_i * (e_i - now), in time units
    entries: Annotated[list[ScheduledSubtask], MANY] = []
    bound: float | None = None  # the solver's proven lower bound, same units
    gap: float | None = None  # relative gap (objective - bound) / objective
    # seconds from the request to the first schedule found (None: not told); left out when None,
    # with every field at its default, so a 0.2.0 task layer reads the reply (it refuses a field it does not know)
    first_schedule_s: float | None = None


class Optimal(Scheduled, frozen=True, kw_only=True, tag="optimal"):
    """Proven optimal."""


class Suboptimal(Scheduled, frozen=True, kw_only=True):
    """A schedule with no proof that none is better."""


class GapReached(Suboptimal, frozen=True, kw_only=True, tag="gap_reached"):
    """Suboptimal: the gap tolerance was reached."""


class TimeLimitFeasible(Suboptimal, frozen=True, kw_only=True, tag="time_limit_feasible"):
    """Suboptimal: the time limit came, with a schedule."""


class NotFound(_Reply, frozen=True, kw_only=True):
    """No schedule."""


class Infeasible(NotFound, frozen=True, kw_only=True, tag="infeasible"):
    """Not found: proven infeasible (``detail`` says by what)."""


class NoSolutionInTime(NotFound, frozen=True, kw_only=True, tag="time_limit_no_solution"):
    """Not found: the time limit came with none."""

    bound: float | None = None  # the solver's bound when it stopped, if it had one


class CheckFailed(_Reply, frozen=True, kw_only=True, tag="check_failed"):
    """A check before solving failed (or the request was refused as too large): nothing was
    solved; ``errors`` says which, each with its place (at least one)."""

    errors: Annotated[list[Error], msgspec.Meta(min_length=1, max_length=10_000)]


class SolverError(_Reply, frozen=True, kw_only=True, tag="solver_error"):
    """The solver itself failed (a crash, an unexpected status, out of memory)."""

    errors: Annotated[list[Error], MANY] = []


# The scheduler's reply: one type per outcome.
SolveReply = Optimal | GapReached | TimeLimitFeasible | Infeasible | NoSolutionInTime | CheckFailed | SolverError


def entries_of(reply: SolveReply) -> list[ScheduledSubtask]:
    """The schedule a reply holds: its entries, or none for an outcome without a schedule."""
    return reply.entries if isinstance(reply, Scheduled) else []


class FlatSolveReply(Wire, frozen=True, kw_only=True):
    """The reply as 0.1 sent and recorded it: one record whose optional fields depend on
    ``solution_type``.  Still read (a recording of 0.1), with a DeprecationWarning, as the
    variant it stands for; 0.4 will no longer read it (the removal announced for 0.3 is put off: the committed recordings/demo.mcap is still of 0.1)."""

    request_id: Name = "solve"
    solution_type: SolutionType
    detail: Text = ""
    objective: int | None = None
    bound: float | None = None
    gap: float | None = None
    solve_time_s: float = 0.0
    build_time_s: float = 0.0
    time_unit_s: int = 60
    now_s: Seconds = 0
    method: Name = "mip"
    entries: Annotated[list[ScheduledSubtask], MANY] = []
    errors: Annotated[list[Error], MANY] = []

    def variant(self) -> SolveReply:
        """The reply of this outcome's own type, with the fields that outcome has. The others
        were empty in this form (no entries without a schedule, no errors without a failure):
        one that is not is a contradiction, refused naming it, never dropped in silence."""
        (kind,) = [k for k in get_args(SolveReply) if k.__struct_config__.tag == self.solution_type]
        keep = {f.name for f in msgspec.structs.fields(kind)}
        given = msgspec.structs.asdict(self)
        for name, value in given.items():
            if name not in keep and name != "solution_type" and value not in (None, []):
                raise DecodeError(Error(code="invalid_field", where=f"$.{name}",
                                        detail=f"a reply of outcome {self.solution_type} has no {name}"))  # fmt: skip
        kept = {name: value for name, value in given.items() if name in keep}
        reply: SolveReply = msgspec.convert({**kept, "solution_type": self.solution_type}, SolveReply)
        return reply


def _read_flat(data: bytes | bytearray | memoryview | str) -> SolveReply:
    flat = decode(data, FlatSolveReply)
    try:
        reply = flat.variant()
    except msgspec.ValidationError as exc:  # a field its outcome needs is missing (a schedule without objective)
        raise DecodeError(Error(code="invalid_field", detail=str(exc)[:500], where="$")) from None
    warnings.warn(
        "a SolveReply in the flat form of 0.1 was read (a recording of 0.1?): it is read as its outcome's type; "
        "0.4 will refuse it",
        DeprecationWarning,
        stacklevel=4,
    )
    return reply


legacy(SolveReply, _read_flat)
