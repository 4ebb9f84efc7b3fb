"""The scheduler's reply (schemas/solve.py): one type per outcome, tagged on the wire by
``solution_type`` as before; the flat record of 0.1 still read, warned, as its outcome's type."""

from __future__ import annotations

import json
import warnings

import msgspec
import pytest

from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import (
    CheckFailed,
    FlatSolveReply,
    GapReached,
    Infeasible,
    NoSolutionInTime,
    NotFound,
    Optimal,
    Scheduled,
    SolveReply,
    SolverError,
    Suboptimal,
    TimeLimitFeasible,
    entries_of,
)

ENTRY = ScheduledSubtask(subtask_id="t1.visit", task_id="t1", start_s=0, end_s=60, start_location="Home",
                         end_location="Lab", priority=2)  # fmt: skip
ERROR = Error(code="window_passed", detail="t1.visit ends at mission 1:00 at the latest", where="subtask t1.visit")
EVERY: list[SolveReply] = [
    Optimal(objective=2, entries=[ENTRY], bound=2.0, gap=0.0),
    GapReached(objective=2, entries=[ENTRY], bound=1.9, gap=0.05),
    TimeLimitFeasible(objective=2, entries=[ENTRY]),
    Infeasible(detail="proven infeasible", method="search"),
    NoSolutionInTime(detail="no schedule in 1 s", bound=1.0),
    CheckFailed(detail="1 check failed", errors=[ERROR]),
    SolverError(detail="boom", errors=[Error(code="solver_error", detail="boom")]),
]


@pytest.mark.parametrize("reply", EVERY, ids=lambda r: r.solution_type)
def test_each_outcome_is_its_own_type_on_the_wire_under_the_same_tag(reply: SolveReply) -> None:
    data = encode(reply)
    assert json.loads(data)["solution_type"] == reply.solution_type  # the field and its values as in 0.1
    again = decode(data, SolveReply)
    assert type(again) is type(reply) and again == reply


def test_the_families_of_the_slides_are_base_types() -> None:
    optimal, gap, limit, infeasible, late, checks, error = EVERY
    assert all(isinstance(r, Scheduled) for r in (optimal, gap, limit))
    assert all(isinstance(r, Suboptimal) for r in (gap, limit)) and not isinstance(optimal, Suboptimal)
    assert all(isinstance(r, NotFound) for r in (infeasible, late))
    assert not any(isinstance(r, Scheduled | NotFound) for r in (checks, error))
    assert [len(entries_of(r)) for r in EVERY] == [1, 1, 1, 0, 0, 0, 0]


def test_a_field_of_another_outcome_is_refused_naming_it() -> None:
    with pytest.raises(DecodeError) as info:  # an infeasible reply has no schedule to carry
        decode(b'{"solution_type": "infeasible", "entries": [], "objective": 3, "bound": 1}', SolveReply)
    assert info.value.error.code == "invalid_field"
    with pytest.raises(DecodeError):  # a failed check says which
        decode(b'{"solution_type": "check_failed"}', SolveReply)


@pytest.mark.parametrize("reply", EVERY, ids=lambda r: r.solution_type)
def test_the_flat_reply_of_0_1_is_read_as_its_outcomes_type_with_a_warning(reply: SolveReply) -> None:
    flat = {"request_id": reply.request_id, "solution_type": reply.solution_type, "detail": reply.detail,
            "objective": getattr(reply, "objective", None), "bound": getattr(reply, "bound", None),
            "gap": getattr(reply, "gap", None), "solve_time_s": 0.0, "build_time_s": 0.0, "time_unit_s": 60,
            "now_s": 0, "method": reply.method, "entries": msgspec.to_builtins(entries_of(reply)),
            "errors": msgspec.to_builtins(getattr(reply, "errors", []))}  # fmt: skip
    with pytest.warns(DeprecationWarning, match="flat form of 0.1"):
        read = decode(json.dumps(flat).encode(), SolveReply)
    assert read == reply


def test_a_flat_reply_whose_outcome_lacks_what_it_needs_is_a_clean_error() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing read, nothing warned
        with pytest.raises(DecodeError) as info:
            decode(b'{"solution_type": "optimal", "objective": null, "entries": [], "errors": []}', SolveReply)
    assert info.value.error.where.startswith("$")
    assert FlatSolveReply(solution_type="infeasible").variant() == Infeasible()
