"""What the scheduler takes on: the largest request it accepts, and what a request
would cost, estimated before anything is built.

A solve's time limit is the caller's promise of a reply within it.  Some
requests cannot keep it whatever the solver does: the shortest travel times
of a map of ten thousand locations take minutes to compute and gigabytes to
hold before the first subtask is looked at.  So before a request is built:

- the deployment's :class:`SolveLimits` cap what a request may ask for: its
  time limit, its pool (subtasks), its map (locations, edges);
- :func:`estimate` says what building it would take: the travel times over
  the map (computed twice: the checks and the problem), the preprocessing of
  every pair of subtasks, the memory of both;
- :func:`refusals` turns a request over a cap, or whose building alone would
  not fit in its time limit or in the scheduler's memory, into ``too_large``
  errors that name the sizes and the limits, and :func:`refused` into the
  reply (``check_failed``: nothing was solved; the task layer keeps the
  schedule in force).

What the estimate lets through still runs under a deadline in a worker
process (worker.py): the estimate refuses early and says why; the deadline
is what keeps the promise.

The coefficients were measured on a loaded 2-core machine (grid maps of 100
to 1600 locations: 19 to 23 ns per unit of ``L (L + E) log2 L`` for one
all-pairs computation; preprocessing 0.16 to 1.1 us per pair of subtasks); a
machine twice as fast refuses a little early, one twice as slow is cut off by
its deadline.  Pure: no clock, no process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import msgspec

from opportune.components.domain.travel import dense
from opportune.schemas.common import Error
from opportune.schemas.solve import CheckFailed, SolveRequest

# seconds per unit of L (L + E) log2 L: both all-pairs computations of the map's travel times
TRAVEL_S_PER_UNIT = 45e-9
# seconds per L^3 of a dense map's Floyd-Warshall (numpy), both computations
FLOYD_S_PER_UNIT = 4e-9
# seconds per ordered pair of subtasks: the preprocessing's bounds and forced orders
PREPROCESS_S_PER_PAIR = 1.1e-6
# bytes per entry of a travel matrix (a list of Python ints: a pointer and the int), two matrices
TRAVEL_BYTES_PER_PAIR = 2 * 36
# bytes per pair of subtasks the preprocessing and the search keep
SUBTASK_BYTES_PER_PAIR = 120
BASE_MB = 300  # an idle worker with Pyomo and HiGHS loaded, a solve's own buffers


class SolveLimits(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The largest request a scheduler accepts (a deployment sets them: the
    scheduler peer's ``limits``); ``grace_s`` is how long past its time limit a
    solve may take to answer before its worker is stopped."""

    max_time_limit_s: Annotated[float, msgspec.Meta(gt=0, le=3600)] = 60.0
    max_subtasks: Annotated[int, msgspec.Meta(ge=1, le=1_000_000)] = 500
    max_locations: Annotated[int, msgspec.Meta(ge=1, le=10_000_000)] = 2000
    max_edges: Annotated[int, msgspec.Meta(ge=0, le=100_000_000)] = 20_000
    max_memory_mb: Annotated[int, msgspec.Meta(ge=256, le=1_048_576)] = 3072
    grace_s: Annotated[float, msgspec.Meta(ge=0, le=60)] = 0.5


# The command line solves one pool file for the one who runs it: no caps on the
# pool, the map or the time limit (they protect a shared scheduler), but the
# same estimate, memory bound and deadline.
OFFLINE = SolveLimits(
    max_time_limit_s=3600, max_subtasks=1_000_000, max_locations=10_000_000, max_edges=100_000_000
)


@dataclass(frozen=True)
class Estimate:
    subtasks: int
    locations: int
    edges: int
    travel_s: float  # the map's shortest travel times, both computations
    preprocess_s: float  # bounds and forced orders over every pair of subtasks
    memory_mb: float

    @property
    def setup_s(self) -> float:
        """Seconds before the first order is tried."""
        return self.travel_s + self.preprocess_s


def estimate(request: SolveRequest) -> Estimate:
    n = len(request.subtasks)
    locations, edges = len(request.map.locations), len(request.map.edges)
    travel_units = locations * (locations + edges) * math.log2(max(2, locations))
    if dense(locations, edges):  # Floyd-Warshall in numpy: L^3 additions of about a nanosecond
        travel_units = min(travel_units, locations**3 * FLOYD_S_PER_UNIT / TRAVEL_S_PER_UNIT)
    memory = BASE_MB + (TRAVEL_BYTES_PER_PAIR * locations**2 + SUBTASK_BYTES_PER_PAIR * n**2) / 1e6
    return Estimate(
        subtasks=n,
        locations=locations,
        edges=edges,
        travel_s=TRAVEL_S_PER_UNIT * travel_units,
        preprocess_s=PREPROCESS_S_PER_PAIR * n * n,
        memory_mb=memory,
    )


def _too_large(detail: str, where: str) -> Error:
    return Error(code="too_large", detail=detail, where=where)


def refusals(request: SolveRequest, limits: SolveLimits) -> list[Error]:
    """Why the scheduler does not take ``request`` on (empty: it does)."""
    limit = request.options.time_limit_s
    e = estimate(request)
    errors = []
    if limit > limits.max_time_limit_s:
        errors.append(_too_large(
            f"a time limit of {limit:g} s is more than this scheduler gives a solve ({limits.max_time_limit_s:g} s)",
            "options.time_limit_s",
        ))  # fmt: skip
    if e.subtasks > limits.max_subtasks:
        errors.append(_too_large(
            f"{e.subtasks} subtasks are more than this scheduler takes in one solve ({limits.max_subtasks})",
            "subtasks",
        ))  # fmt: skip
    if e.locations > limits.max_locations:
        errors.append(_too_large(
            f"a map of {e.locations} locations is more than this scheduler takes ({limits.max_locations})",
            "map.locations",
        ))  # fmt: skip
    if e.edges > limits.max_edges:
        errors.append(_too_large(
            f"a map of {e.edges} edges is more than this scheduler takes ({limits.max_edges})", "map.edges"
        ))  # fmt: skip
    if errors:
        return errors
    if e.setup_s > limit:
        errors.append(_too_large(
            f"{e.subtasks} subtasks on a map of {e.locations} locations and {e.edges} edges take about "
            f"{e.setup_s:.1f} s to set up ({e.travel_s:.1f} s of travel times, {e.preprocess_s:.1f} s of "
            f"preprocessing) before any solving: more than the time limit of {limit:g} s",
            "request",
        ))  # fmt: skip
    if e.memory_mb > limits.max_memory_mb:
        errors.append(_too_large(
            f"{e.subtasks} subtasks on a map of {e.locations} locations need about {e.memory_mb:.0f} MB, "
            f"more than this scheduler's {limits.max_memory_mb} MB",
            "request",
        ))  # fmt: skip
    return errors


def refused(request: SolveRequest, errors: list[Error]) -> CheckFailed:
    """The reply to a request not taken on: nothing was built or solved."""
    return CheckFailed(
        request_id=request.request_id,
        detail="too large for this scheduler: " + "; ".join(e.detail for e in errors),
        errors=errors,
        method="limits",
        time_unit_s=request.options.time_unit_s,
        now_s=request.now_s,
    )
