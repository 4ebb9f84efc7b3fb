"""The scheduler's steps in order, and their outcome as a typed reply.

``plan`` is the scheduler: (subtasks, building, state, now, options) ->
:class:`~opportune.schemas.solve.SolveReply`.  It never raises on a
solvable-or-not question: bad input, failed checks and solver errors are
outcomes with their errors listed.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import msgspec

from opportune.components.domain.subtasks import check_subtasks
from opportune.components.errors import InputError
from opportune.schemas.common import Error
from opportune.schemas.map import Map
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import (
    CheckFailed,
    GapReached,
    Infeasible,
    NoSolutionInTime,
    Optimal,
    Scheduled,
    SolveOptions,
    SolveReply,
    SolveRequest,
    SolverError,
    TimeLimitFeasible,
)
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

from . import feasible, heuristic, neighbourhood, route_bound
from .checks import precheck
from .mip import ABS_GAP, run_mip
from .preprocess import Facts, derive
from .problem import Problem, build_problem
from .search import ExactSearch, search
from .timing import cost, earliest_times

log = logging.getLogger("opportune.scheduler")


# Told each schedule found on the way, before the final reply (a worker stopped
# at its deadline answers with the last one: worker.py).
Progress = Callable[[SolveReply], None]


@dataclass(frozen=True)
class Timing:
    """Where a solve's time went: building (everything but the solver) and the solver itself."""

    build_s: float = 0.0
    solve_s: float = 0.0

    @staticmethod
    def since(t0: float, solving_from: float | None = None) -> Timing:
        """From ``t0`` to now, the solver's part from ``solving_from`` on (none if None)."""
        now = time.perf_counter()
        if solving_from is None:
            return Timing(build_s=now - t0)
        return Timing(build_s=solving_from - t0, solve_s=now - solving_from)


@dataclass(frozen=True)
class Grid:
    """What every reply says of its times: the unit, and the instant unit 0 stands for.
    One constructor per outcome: the reply's type is its outcome."""

    time_unit_s: int
    now_s: int

    def check_failed(self, detail: str, errors: Sequence[Error]) -> CheckFailed:
        return CheckFailed(detail=detail, errors=list(errors), time_unit_s=self.time_unit_s, now_s=self.now_s)

    def infeasible(self, detail: str, method: str = "mip", timing: Timing = Timing()) -> Infeasible:
        return Infeasible(detail=detail, method=method, build_time_s=timing.build_s, solve_time_s=timing.solve_s,
                          time_unit_s=self.time_unit_s, now_s=self.now_s)  # fmt: skip

    def no_schedule(self, detail: str, method: str = "mip", timing: Timing = Timing(),
                    bound: float | None = None) -> NoSolutionInTime:  # fmt: skip
        return NoSolutionInTime(detail=detail, method=method, bound=bound, build_time_s=timing.build_s,
                                solve_time_s=timing.solve_s, time_unit_s=self.time_unit_s, now_s=self.now_s)  # fmt: skip

    def solver_error(self, detail: str, errors: Sequence[Error], timing: Timing = Timing()) -> SolverError:
        return SolverError(detail=detail, errors=list(errors), build_time_s=timing.build_s,
                           solve_time_s=timing.solve_s, time_unit_s=self.time_unit_s, now_s=self.now_s)  # fmt: skip

    def scheduled(
        self,
        kind: type[Optimal] | type[GapReached] | type[TimeLimitFeasible],
        objective: int,
        entries: Sequence[ScheduledSubtask] = (),
        *,
        bound: float | None = None,
        gap: float | None = None,
        method: str = "mip",
        timing: Timing = Timing(),
        detail: str = "",
    ) -> Optimal | GapReached | TimeLimitFeasible:
        return kind(objective=objective, entries=list(entries), bound=bound, gap=gap, method=method, detail=detail,
                    build_time_s=timing.build_s, solve_time_s=timing.solve_s, time_unit_s=self.time_unit_s,
                    now_s=self.now_s)  # fmt: skip


def _grid(p: Problem) -> Grid:
    return Grid(p.time_unit_s, p.now_s)


def solve_request(request: SolveRequest, progress: Progress | None = None) -> SolveReply:
    reply = plan(
        request.subtasks,
        request.map,
        request.state,
        request.now_s,
        request.options,
        request.completed,
        request.hint,
        progress,
    )
    return _with_id(reply, request.request_id)


def plan(
    subtasks: Sequence[Subtask],
    building: Map,
    state: RobotState,
    now_s: int,
    options: SolveOptions | None = None,
    completed: Mapping[str, int] | None = None,
    hint: Sequence[str] = (),
    progress: Progress | None = None,
) -> SolveReply:
    """Schedule ``subtasks``; ``hint`` is the previous order (subtask ids), a start."""
    options = options or SolveOptions()
    t0 = time.perf_counter()
    grid = Grid(options.time_unit_s, now_s)
    outside = {*(completed or {}), *([state.running.subtask_id] if state.running else [])}
    errors = check_subtasks(subtasks, building, outside=outside) if subtasks else []
    errors += _check_state(state, building, subtasks, completed or {})
    if errors:
        return grid.check_failed("the pool is not well formed", errors)
    try:
        problem = build_problem(subtasks, building, state, now_s, options, completed)
    except InputError as exc:
        return grid.check_failed("the map is not well formed", exc.errors)
    errors = precheck(problem)
    if errors:
        return grid.check_failed(f"{len(errors)} check(s) failed before solving", errors)
    if problem.n == 0:
        return grid.scheduled(Optimal, 0, bound=0.0, gap=0.0, detail="nothing to schedule")
    return solve_problem(problem, options, t0, hint, progress)


def solve_problem(
    p: Problem,
    options: SolveOptions,
    t0: float | None = None,
    hint: Sequence[str] = (),
    progress: Progress | None = None,
) -> SolveReply:
    """:func:`_solve_problem`, its reply saying when its first schedule was found."""
    t0 = time.perf_counter() if t0 is None else t0
    first: list[float] = []
    reply = _solve_problem(p, options, t0, hint, progress, first)
    if isinstance(reply, Scheduled) and reply.first_schedule_s is None:
        found = first[0] if first else reply.build_time_s + reply.solve_time_s
        reply = msgspec.structs.replace(reply, first_schedule_s=round(found, 4))
    return reply


def _solve_problem(
    p: Problem,
    options: SolveOptions,
    t0: float,
    hint: Sequence[str],
    progress: Progress | None,
    first: list[float],
) -> SolveReply:
    """Preprocess, a quick start, the exact search, a full start, a feasibility
    search while there is no schedule, then improvement and the MIP.

    Budgets adapt to the pool and to what each step achieves (docs/model.md,
    "How Opportune solves it fast").  Three rules hold throughout: a schedule
    found at any point is kept and returned (the reply is the best of all
    steps); "no schedule" is said as a proof only by the exact search or the
    MIP; and every step stops once a proof is in hand (the exact search's
    end, or the best schedule reaching the root's lower bound).  The exact
    search has its turn before any heuristic spends its share, so a pool it
    proves at once is proven at once.
    """
    deadline = t0 + options.time_limit_s
    grid = _grid(p)
    facts = derive(p) if options.model == "opportune" else None
    if facts is not None and facts.infeasible:
        return grid.infeasible(f"proven infeasible before solving: {facts.infeasible}", "preprocess",
                               Timing.since(t0))  # fmt: skip
    best = _Best(p, progress, t0, first)
    index = {s.id: k for k, s in enumerate(p.subtasks)}
    hinted = [index[h] for h in hint if h in index]
    limit = options.time_limit_s
    if facts is None or options.search_share == 0:
        # the paper's formulation, or the MIP alone (asked for): a start, then the MIP
        if options.warm_start:
            repair_s = 0.9 * (deadline - time.perf_counter()) if p.n >= LNS_FROM else min(1.0, 0.1 * limit)
            found = heuristic.initial_order(p, budget_s=min(1.0, 0.1 * limit), hint=hinted, repair_s=max(0.0, repair_s))
            best.offer(found[0] if found else None, "heuristic")
        if facts is None:
            return _solve_mip(p, options, facts, best, t0, deadline)
        return _mip_or_best(p, options, facts, best, t0, deadline)
    try:
        floor = _root_bound(p, facts)  # no schedule costs less: one that costs this much is optimal
    except Exception as exc:  # a bug in the search is reported, never a crash
        log.exception("exact search failed")
        return grid.solver_error(f"exact search: {type(exc).__name__}: {exc}",
                                 [Error(code="solver_error", detail=str(exc)[:500])])  # fmt: skip

    def proven() -> SolveReply | None:
        if best.order is None or best.objective is None or best.objective - floor >= ABS_GAP + 1e-9:
            return None
        return _reply(p, best.order, Optimal, float(floor), best.method, Timing.since(t0))

    tree: list[ExactSearch] = []  # one search for the whole solve: each round goes on where the last stopped

    def exact(budget: float) -> SolveReply | None:
        """A round of the exact search, with the best so far to beat; the reply when it settles the pool."""
        nonlocal floor  # the search's route bound, once there, raises it
        t1 = time.perf_counter()
        try:
            if not tree:
                later = route_bound.later(p, facts, left)  # the bound that counts the travel between subtasks
                tree.append(ExactSearch(p, facts, enough=floor, later=later))  # it ends at the root's bound too
            searched = tree[0].run(max(0.0, budget), best.start())
        except Exception as exc:  # a bug in the search is reported, never a crash
            log.exception("exact search failed")
            return grid.solver_error(f"exact search: {type(exc).__name__}: {exc}",
                                     [Error(code="solver_error", detail=str(exc)[:500])])  # fmt: skip
        timing = Timing.since(t0, t1)
        floor = max(floor, searched.bound or 0)
        if searched.complete and searched.order is None and best.order is None:
            return grid.infeasible(f"proven infeasible by exhaustive search ({searched.nodes} nodes)", "search",
                                   timing)  # fmt: skip
        best.offer(searched.order, "search")
        if searched.complete:  # nothing better than the best exists: it is optimal
            assert best.order is not None
            return _reply(p, best.order, Optimal, float(best.objective or 0), "search", timing)
        return proven()

    def left() -> float:
        return max(0.0, deadline - time.perf_counter())

    mip_pays = _mip_can_pay_off(p)
    large = p.n >= LNS_FROM
    share = max(options.search_share, SEARCH_SHARE) if mip_pays else 1.0  # the MIP's share is kept for it
    # 1. a quick start: the constructions that time each order once (milliseconds)
    if options.warm_start:
        found = heuristic.initial_order(p, budget_s=min(1.0, 0.1 * limit), hint=hinted, quick=True)
        best.offer(found[0] if found else None, "heuristic")
        if (done := proven()) is not None:
            return done
    probe = (FIRST_SEARCH_SHARE if large else 1.0) * share  # the exact search's first round
    # 2. no schedule yet: on a small pool the exact search first (it settles most
    # such pools at once, proving "none" in milliseconds), then the feasibility
    # search and the exact search in turn, each for a doubling slice, so that
    # neither starves the other: the first finds schedules where windows are
    # wide or the pool is large, the second proves "none"
    if best.order is None and not large and (done := exact(min(probe, NO_START_SEARCH_SHARE) * left())) is not None:
        return done
    if best.order is None and left() > 0.02:
        mender = feasible.Mender(p, heuristic.closest_orders(p, facts))
        slice_s = max(0.02, FEASIBLE_SLICE * left())
        while best.order is None and left() > 0.02:
            best.offer(mender.run(time.perf_counter() + min(slice_s, left())), "feasibility")
            if best.order is not None or left() < 0.02:
                break
            if (done := exact(min(slice_s * (LARGE_EXACT_SLICE if large else 1.0), left()))) is not None:
                return done
            slice_s *= 2
        if (done := proven()) is not None:
            return done
    # 3. the exact search, before any improving heuristic's share: on a small
    # pool its share; on a large one a glimpse from the quick start (a proof
    # that needs no better bound comes at once), then 4. the full start's
    # insertion (cheapest insertion under three orders, from the best so far),
    # then a short round with that bound, where an easy proof comes: given its
    # first round with only the quick start's bound, such pools took a second
    # to prove and more.  The start's moves of one subtask (two thirds of its
    # time) come after that round.  The search goes on where it stopped each
    # time (ExactSearch): a round is never lost.
    full_start = large and options.warm_start
    if full_start and best.order is not None and left() > 0.05:
        if (done := exact(GLIMPSE_SHARE * probe * left())) is not None:
            return done
        found = heuristic.initial_order(p, budget_s=min(1.0, 0.1 * limit, 0.5 * left()), hint=best.order or hinted,
                                        mend=False, improve=False)  # fmt: skip
        best.offer(found[0] if found else None, "heuristic")
        if (done := proven()) is not None:
            return done
    if best.order is not None and left() > 0.02 and (done := exact(probe * left())) is not None:
        return done
    if full_start and best.order is not None and left() > 0.05:
        best.offer(heuristic.improve_moves(p, best.order, min(1.0, 0.1 * limit, 0.5 * left())), "heuristic")
        if (done := proven()) is not None:
            return done
    # 5. improve: on a large pool the neighbourhood search to its first local
    # optimum, a long round of the exact search, the neighbourhood search again;
    # on a small one the exact search again with what is left of its share
    if best.order is not None and large:
        lns_end = time.perf_counter() + LNS_SHARE * left()
        best.offer(neighbourhood.improve(p, best.order, lns_end, widen=False, enough=int(floor)), "neighbourhood")
        if (done := proven()) is not None:
            return done
        if (done := exact(left() * (LONG_SEARCH_SHARE if p.n >= 2 * LNS_FROM else 1.0) * share)) is not None:
            return done
        if left() > 0.05:
            best.offer(neighbourhood.improve(p, best.order, deadline - 0.02, enough=int(floor)), "neighbourhood")
            if (done := proven()) is not None:
                return done
            if left() > EARLY_END_S:
                # it ended before the limit: no window it tries (its widths, its starts) has a
                # better order.  The exact search is cut at its share, not finished, but giving it
                # the rest proved nothing more on three pools where this happens
                # (bench/results/issue28-long), so the reply comes now and says why it is early
                # (its type is still "time limit": the wire has no other)
                ended = (f"the searches ended at {time.perf_counter() - t0:.1f} s of the {limit:g} s limit: "
                         "the neighbourhood search found no better order of any window it tries; ")  # fmt: skip
                return _mip_or_best(p, options, facts, best, t0, deadline, floor, ended)
    return _mip_or_best(p, options, facts, best, t0, deadline, floor)


def _mip_or_best(
    p: Problem, options: SolveOptions, facts: Facts, best: _Best, t0: float, deadline: float, floor: int = 0,
    ended: str = "",
) -> SolveReply:
    """The MIP for what is left open where it can pay off and be set up in time; else the best so far
    (``ended``: why that comes before the limit, the start of its detail)."""
    mip_pays = _mip_can_pay_off(p) or options.search_share == 0  # 0: the MIP alone, asked for
    if mip_pays and deadline - time.perf_counter() >= MIP_SETUP_S_PER_PAIR * p.n * p.n:
        return _solve_mip(p, options, facts, best, t0, deadline, floor)
    # Building the MIP and handing it to HiGHS alone would overrun the time
    # limit (the limit is the caller's promise, a reply within it), or the
    # pool is too large for it to improve on the rest: the best so far is the answer.
    timing = Timing.since(t0)
    left = max(0.0, deadline - time.perf_counter())
    setup = MIP_SETUP_S_PER_PAIR * p.n * p.n
    detail = (
        f"no time for the MIP: about {setup:.1f} s to set up for {p.n} subtasks, {left:.2f} s left"
        if mip_pays
        else f"the MIP is skipped for {p.n} subtasks: it cannot improve on the searches in {options.time_limit_s} s"
    )
    if best.order is None:
        return _grid(p).no_schedule(detail, "heuristic", timing)
    reply = _reply(p, best.order, TimeLimitFeasible, float(floor) if floor else None, best.method, timing)
    return msgspec.structs.replace(reply, detail=ended + detail)


# Seconds to build the Pyomo model and load it into HiGHS, per ordered pair of
# subtasks (the model has a few constraints per pair), measured on a 2-core
# machine (loaded): 1.5 to 2.4 s for 200 subtasks.  Used to skip a MIP that cannot start
# solving before the time limit.
MIP_SETUP_S_PER_PAIR = 6e-5
# The exact search's share of what is left when the MIP follows it; the
# neighbourhood search runs on pools of at least LNS_FROM subtasks; above
# MIP_MAX_SUBTASKS the MIP is not built: on the bench's pools of 20 and more
# it proved none in 10 s (its bound stays 20-30 % below the optimum) and
# found nothing the searches had not, while each second it takes is a second
# the exact search, which proves what gets proven there, does not get.
SEARCH_SHARE = 0.85
LNS_FROM = 25
MIP_MAX_SUBTASKS = 16
# On pools of LNS_FROM and more: the first, short round of the exact search;
# the most the first neighbourhood search may take (it stops at its first
# local optimum); and, from 2 * LNS_FROM on, where proofs are rare, the long
# round's share, the rest going to the neighbourhood search with wider windows.
FIRST_SEARCH_SHARE = 0.1
# Of that first round, the part given before the full start, from the quick
# start's bound (20 ms at 10 s): a proof that needs no better bound comes in it;
# a longer glimpse proved no more of the office pools of 30 (most proofs there
# take 0.1-0.5 s with either bound) and delayed the proofs that come at once
# from the full start's bound (which takes 0.1-0.5 s of CPU at 30-50 subtasks).
GLIMPSE_SHARE = 0.02
# A small pool whose constructions all failed: the exact search takes at most
# this share of what is left (it proves "no schedule" or finds one at once on
# most such pools), then the repair search gets the rest.
NO_START_SEARCH_SHARE = 0.5
LNS_SHARE = 0.3
# more time left than this after the last neighbourhood search: the solve ended early, and says so
EARLY_END_S = 0.5
LONG_SEARCH_SHARE = 0.6
# With no schedule from the quick start: the first slice of the feasibility
# search (then of the exact search), as a share of what is left; each next
# pair of slices is twice as long.
FEASIBLE_SLICE = 0.05
# On a large pool the exact search's slice beside it, as a share of the feasibility
# search's: it seldom proves "none" there, and the feasibility search on pools of
# 200 needs 0.3-1 s of its own (the second generator's, loaded machine), which
# alternating slices of equal length made 1.5-2 s.
LARGE_EXACT_SLICE = 0.25


def _mip_can_pay_off(p: Problem) -> bool:
    return p.n <= MIP_MAX_SUBTASKS


class _Best:
    """The best schedule so far: every step offers its own, the best is kept
    (and told to ``progress``, so a solve stopped at its deadline still has it)."""

    def __init__(self, p: Problem, progress: Progress | None = None, t0: float = 0.0,
                 first: list[float] | None = None) -> None:  # fmt: skip
        self.p = p
        self.progress, self.t0 = progress, t0
        self.first = first if first is not None else []  # when the first schedule was found (s from t0)
        self.order: list[int] | None = None
        self.objective: int | None = None
        self.method = "heuristic"

    def offer(self, order: list[int] | None, method: str) -> None:
        if order is None:
            return
        times = earliest_times(self.p, order)
        if times is None:
            return
        c = cost(self.p, order, times[1])
        if self.objective is None or c < self.objective:
            if not self.first:
                self.first.append(time.perf_counter() - self.t0)
            self.order, self.objective, self.method = list(order), c, method
            if self.progress is not None:
                told = _reply(self.p, self.order, TimeLimitFeasible, None, method, Timing.since(self.t0))
                self.progress(msgspec.structs.replace(told, first_schedule_s=round(self.first[0], 4)))

    def start(self) -> heuristic.Start | None:
        if self.order is None:
            return None
        times = earliest_times(self.p, self.order)
        assert times is not None
        return (self.order, times[0], times[1])


def _root_bound(p: Problem, facts: Facts) -> int:
    """A bound on the whole pool that sees the travel its rooms force (for the MIP's cut)."""
    found = search(p, facts, 0.0, None, use_entries=True, root_only=True)
    return int(found.bound or 0)


def _solve_mip(
    p: Problem, options: SolveOptions, facts: Facts | None, best: _Best, t0: float, deadline: float, floor: int = 0
) -> SolveReply:
    """The MIP from the best order so far; ``floor``: a bound proven before it (the search's, its
    route bound's), given to HiGHS as a cut and kept as the reply's bound when HiGHS ends lower."""
    grid = _grid(p)
    try:
        cut = max(_root_bound(p, facts), floor) if facts is not None else (floor or None)
        outcome = run_mip(
            p,
            options.model,
            facts,
            best.start(),
            deadline - time.perf_counter(),
            options.gap,
            options.threads,
            lower_bound=cut,
        )
    except Exception as exc:  # a solver failure is an outcome, never a crash
        log.exception("solver failed")
        return grid.solver_error(f"{type(exc).__name__}: {exc}", [Error(code="solver_error", detail=str(exc)[:500])])
    timing = Timing(build_s=time.perf_counter() - t0 - outcome.solve_time_s, solve_s=outcome.solve_time_s)
    if outcome.status == "infeasible" and best.order is None:
        detail = "proven infeasible: no order meets every window, dependency and cool-down"
        return grid.infeasible(detail, timing=timing)
    if outcome.status.startswith("error") and best.order is None:
        return grid.solver_error(outcome.status, [Error(code="solver_status", detail=outcome.status)], timing)
    best.offer(outcome.order, "mip")
    # HiGHS's bound can end below the cut it was given (a pool it hardly searched): the cut holds
    known = [b for b in (outcome.bound, float(cut) if cut else None) if b is not None]
    bound = max(known) if known else None
    if best.order is None:
        detail = f"no schedule found in {options.time_limit_s} s"
        return grid.no_schedule(detail, timing=timing, bound=bound)
    kind = GapReached if outcome.status == "optimal" else TimeLimitFeasible
    reply = _reply(p, best.order, kind, bound, best.method, timing)
    if isinstance(reply, Optimal):  # a bound settled it, whoever found the schedule: the MIP's, or the cut
        return msgspec.structs.replace(reply, method="mip") if bound == outcome.bound else reply
    if outcome.status.startswith("error"):  # not the limit: the solver gave up; the best schedule stands
        found = "its own" if best.method == "mip" else f"the best found before it ({best.method})"
        return msgspec.structs.replace(
            reply, detail=f"the MIP stopped after {outcome.solve_time_s:.1f} s ({outcome.status}): {found}"
        )
    if best.method != "mip":
        reply = msgspec.structs.replace(reply, detail=f"the MIP found nothing better in {options.time_limit_s} s")
    return reply


def _reply(
    p: Problem,
    order: list[int],
    kind: type[Optimal] | type[GapReached] | type[TimeLimitFeasible],
    bound: float | None,
    method: str,
    timing: Timing,
) -> Optimal | GapReached | TimeLimitFeasible:
    """The reply for an order, at its earliest times; proven optimal when the
    objective is within one unit of the bound (the objective is an integer)."""
    times = earliest_times(p, order)
    assert times is not None
    starts, ends = times
    objective = cost(p, order, ends)
    gap = max(0.0, (objective - bound) / max(1, abs(objective))) if bound is not None else None
    if bound is not None and objective - bound < ABS_GAP + 1e-9:
        kind = Optimal
    entries = [
        ScheduledSubtask(
            subtask_id=p.subtasks[k].id,
            task_id=p.subtasks[k].task_id,
            start_s=p.to_seconds(s),
            end_s=p.to_seconds(e),
            start_location=p.subtasks[k].start_location,
            end_location=p.subtasks[k].end_location,
            priority=p.priority[k],
            # how late it is expected to end (only a soft window may be passed)
            late_s=max(0, p.to_seconds(e) - p.subtasks[k].latest_end_s),
        )
        for k, s, e in zip(order, starts, ends, strict=True)
    ]
    return _grid(p).scheduled(kind, objective, entries, bound=bound, gap=gap, method=method, timing=timing)


def _check_state(
    state: RobotState, building: Map, subtasks: Sequence[Subtask], completed: Mapping[str, int]
) -> list[Error]:
    known = {loc.name for loc in building.locations}
    errors = []
    if state.location not in known:
        errors.append(
            Error(
                code="unknown_location",
                detail=f"the robot is at unknown location {state.location!r}",
                where="state.location",
            )
        )
    if state.running is not None and state.running.end_location not in known:
        errors.append(
            Error(
                code="unknown_location",
                detail=f"the running subtask ends at unknown location {state.running.end_location!r}",
                where="state.running.end_location",
            )
        )
    return errors


def _with_id(reply: SolveReply, request_id: str) -> SolveReply:
    import msgspec

    return msgspec.structs.replace(reply, request_id=request_id)
