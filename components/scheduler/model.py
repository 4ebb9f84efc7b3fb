"""The slides' MIP, built with Pyomo.

Variables: ``s_i``, ``e_i`` (integer start and end, in units from now) and
``Previous(k, j)`` (binary: k is right before j; k may be the robot's origin,
written ``ORIGIN``).  The order is one chain from the robot's origin: every
subtask has exactly one predecessor and at most one successor; since every
subtask lasts at least one unit (``o_i >= 1``) times rise strictly along the
chain, so no sub-cycle can close.

Two formulations of the same model, selectable by ``SolveOptions.model``:

``paper``
    the constraints as printed on the slides, with one global big-M
    (the horizon) on every implication.
``opportune``
    the same feasible set, written tighter: arcs that no schedule can use
    are left out (windows, dependencies), each implication gets the
    smallest big-M its windows allow, and the travel into a subtask is
    written exactly from its predecessor, with no big-M at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import pyomo.environ as pyo

from .preprocess import Facts, derive
from .problem import Problem

ORIGIN = -1


@dataclass
class Built:
    model: pyo.ConcreteModel
    arcs: list[tuple[int, int]]


def arcs_opportune(p: Problem, f: Facts) -> list[tuple[int, int]]:
    """Arcs a schedule may use, given the forced orders and the bounds."""
    arcs: list[tuple[int, int]] = []
    has_forced_pred = [False] * p.n
    for i in range(p.n):
        for j in f.before[i]:
            has_forced_pred[j] = True
    for j in range(p.n):
        if p.travel_in(None, j) is not None and not has_forced_pred[j]:
            arcs.append((ORIGIN, j))
        for i in range(p.n):
            if i == j or f.forced(j, i):
                continue
            t = p.travel_in(i, j)
            if t is None:
                continue
            # right before j: nothing may be forced in between
            if any(f.forced(k, j) for k in f.before[i]):
                continue
            if f.ee[i] + p.gap > f.ls[j] or f.ee[i] + p.gap + t + p.min_duration(j) > f.le[j]:
                continue
            arcs.append((i, j))
    return arcs


def arcs_paper(p: Problem) -> list[tuple[int, int]]:
    arcs = [(ORIGIN, j) for j in range(p.n) if p.travel_in(None, j) is not None]
    arcs += [(i, j) for j in range(p.n) for i in range(p.n) if i != j and p.travel_in(i, j) is not None]
    return arcs


def build(p: Problem, formulation: str, facts: Facts | None = None) -> Built:
    if formulation == "paper":
        return _build_paper(p)
    return _build_opportune(p, facts or derive(p))


# Every constraint is a named block, named as the slides name what it says, so a
# model written out (``model.write("pool.lp")``) reads: ``depends(3)``,
# ``cooldown(3)``, ``previous_travel(2_5)``, ``room_entry(4)``.

Arc = tuple[int, int]


def _chain(m: pyo.ConcreteModel, p: Problem, arcs: list[Arc]) -> dict[int, list[Arc]]:
    """One chain from the origin (the slides' ``Previous``): exactly one arc into
    each subtask, at most one out of each, one out of the origin.  Returns the
    arcs into each subtask."""
    into: dict[int, list[Arc]] = {j: [] for j in range(p.n)}
    out_of: dict[int, list[Arc]] = {i: [] for i in [ORIGIN, *range(p.n)]}
    for a in arcs:
        out_of[a[0]].append(a)
        into[a[1]].append(a)
    m.chain_in = pyo.Constraint(range(p.n), rule=lambda m, j: sum(m.prev[a] for a in into[j]) == 1)
    leaving = [i for i in range(p.n) if out_of[i]]
    m.chain_out = pyo.Constraint(leaving, rule=lambda m, i: sum(m.prev[a] for a in out_of[i]) <= 1)
    if p.n:
        m.chain_origin = pyo.Constraint(expr=sum(m.prev[a] for a in out_of[ORIGIN]) == 1)
    return into


def _cooldowns(m: pyo.ConcreteModel, p: Problem) -> None:
    """``Depends(j, i) => e_i < s_j`` and ``Depends(j, i) => c_j >= e_j - e_i``."""
    dependants = [j for j in range(p.n) if p.depends[j] is not None]
    cooled = [j for j in dependants if p.cooldown[j] is not None]

    def after(m: pyo.ConcreteModel, j: int) -> pyo.Expression:
        return m.s[j] >= m.e[p.depends[j]] + p.gap

    def cooldown(m: pyo.ConcreteModel, j: int) -> pyo.Expression:
        return m.e[j] - m.e[p.depends[j]] <= p.cooldown[j]

    m.depends = pyo.Constraint(dependants, rule=after)
    m.cooldown = pyo.Constraint(cooled, rule=cooldown)


def _build_opportune(p: Problem, f: Facts) -> Built:
    arcs = arcs_opportune(p, f)
    n = range(p.n)
    g = p.gap
    m = pyo.ConcreteModel(name="opportune")
    m.s = pyo.Var(n, domain=pyo.Integers, bounds=lambda _m, i: (f.es[i], f.ls[i]))
    m.e = pyo.Var(n, domain=pyo.Integers, bounds=lambda _m, i: (f.ee[i], f.le[i]))
    m.prev = pyo.Var(arcs, domain=pyo.Binary)
    free = [(i, j) for i in n for j in n if i < j and not f.forced(i, j) and not f.forced(j, i)]
    m.order = pyo.Var(free, domain=pyo.Binary)  # 1: i somewhere before j
    into = _chain(m, p, arcs)

    # Previous(i, j) => e_j >= s_j + o_j + d(l^e_i, l^s_j) + d(l^s_j, l^e_j): with
    # exactly one predecessor the travel into j is a sum over its arcs, no big-M
    def travel(m: pyo.ConcreteModel, j: int) -> pyo.Expression:
        d_in = sum((p.travel_in(None if a[0] == ORIGIN else a[0], j) or 0) * m.prev[a] for a in into[j])
        return m.e[j] >= m.s[j] + p.operation[j] + (p.inner(j) or 0) + d_in

    m.previous_travel = pyo.Constraint(n, rule=travel)
    _serve_by(m, p, into)
    # Previous(i, j) => s_i < e_i < s_j, where preprocessing proved i before j: no variable
    forced = [(i, j) for i in n for j in f.before[i] if f.le[i] + g > f.es[j]]  # else the bounds say it
    m.forced_order = pyo.Constraint(forced, rule=lambda m, i, j: m.s[j] >= m.e[i] + g)
    # the order through the others (not Previous(i, j) => s_i < s_k < s_j): one
    # binary per free pair, each big-M the smallest its windows allow
    ahead = [(i, j) for i, j in free if f.le[i] + g - f.es[j] > 0]
    behind = [(i, j) for i, j in free if f.le[j] + g - f.es[i] > 0]
    m.order_ahead = pyo.Constraint(
        ahead, rule=lambda m, i, j: m.s[j] >= m.e[i] + g - (f.le[i] + g - f.es[j]) * (1 - m.order[i, j])
    )
    m.order_behind = pyo.Constraint(
        behind, rule=lambda m, i, j: m.s[i] >= m.e[j] + g - (f.le[j] + g - f.es[i]) * m.order[i, j]
    )
    arcset = set(arcs)
    m.previous_in_order = pyo.Constraint(
        [(i, j) for i, j in free if (i, j) in arcset], rule=lambda m, i, j: m.prev[i, j] <= m.order[i, j]
    )
    m.previous_against_order = pyo.Constraint(
        [(i, j) for i, j in free if (j, i) in arcset], rule=lambda m, i, j: m.prev[j, i] <= 1 - m.order[i, j]
    )
    _cooldowns(m, p)
    _entry_cuts(m, p, into)
    m.obj = pyo.Objective(expr=_objective(m, p), sense=pyo.minimize)
    return Built(model=m, arcs=arcs)


def _serve_by(m: pyo.ConcreteModel, p: Problem, into: dict[int, list[Arc]]) -> None:
    """The latest service start: the robot has arrived by it, ``s_j + d(l^e_prev, l^s_j) <= serve_by_j``,
    the travel in written over j's arcs (exactly one is taken).  The ready time needs no constraint: it is
    a bound on the end (``e_j >= ready_j + o_j + d(l^s_j, l^e_j)``), in the variables' bounds."""
    bounded = [j for j in range(p.n) if p.serve_by and p.serve_by[j] is not None]

    def arrive(m: pyo.ConcreteModel, j: int) -> pyo.Expression:
        d_in = sum((p.travel_in(None if a[0] == ORIGIN else a[0], j) or 0) * m.prev[a] for a in into[j])
        return m.s[j] + d_in <= p.serve_by[j]

    m.serve_by = pyo.Constraint(bounded, rule=arrive)


def _objective(m: pyo.ConcreteModel, p: Problem) -> pyo.Expression:
    """``sum p_j e_j``, plus ``p_j w_j late_j`` for each soft window, where
    ``late_j >= e_j - due_j`` and ``late_j >= 0`` (minimizing keeps it exact)."""
    soft = [j for j in range(p.n) if p.late_cost and p.late_cost[j]]
    total = sum(p.priority[j] * m.e[j] for j in range(p.n))
    if not soft:
        return total
    m.late = pyo.Var(soft, domain=pyo.NonNegativeIntegers)
    m.lateness = pyo.Constraint(soft, rule=lambda m, j: m.late[j] >= m.e[j] - p.due[j])
    return total + sum(p.priority[j] * p.late_cost[j] * m.late[j] for j in soft)


def entry_rooms(p: Problem) -> list[int]:
    """Rooms the chain must enter from elsewhere: some subtask starts there,
    the robot is not there, and no subtask ends there by its own travel (an
    escort from another room)."""
    reached_inside = {p.end_loc[j] for j in range(p.n) if p.start_loc[j] != p.end_loc[j]}
    rooms = {p.start_loc[j] for j in range(p.n)}
    return sorted(r for r in rooms if r != p.origin and r not in reached_inside)


def _entry_cuts(m: pyo.ConcreteModel, p: Problem, into: dict[int, list[Arc]]) -> None:
    """Travel the order forces, as cuts: into each room of :func:`entry_rooms`
    at least one arc comes from another room.  The LP relaxation otherwise
    spreads the subtasks of one room over arcs among themselves, at no travel."""
    entering: dict[int, list[Arc]] = {}
    for room in entry_rooms(p):
        arcs = [a for j in range(p.n) if p.start_loc[j] == room for a in into[j]
                if a[0] == ORIGIN or p.end_loc[a[0]] != room]  # fmt: skip
        if arcs:
            entering[room] = arcs
    m.room_entry = pyo.Constraint(list(entering), rule=lambda m, r: sum(m.prev[a] for a in entering[r]) >= 1)


def _build_paper(p: Problem) -> Built:
    """The slides' constraints as printed, with one global big-M."""
    arcs = arcs_paper(p)
    n = range(p.n)
    m = pyo.ConcreteModel(name="paper")
    horizon = max([*p.wmax, p.origin_time]) + p.gap + 1

    def inner(i: int) -> int:
        return p.inner(i) or 0

    m.s = pyo.Var(
        n, domain=pyo.Integers, bounds=lambda _m, i: (p.wmin[i], p.wmax[i] - p.operation[i] - inner(i))
    )
    m.e = pyo.Var(n, domain=pyo.Integers, bounds=lambda _m, i: (p.earliest_end(i), p.wmax[i]))
    m.prev = pyo.Var(arcs, domain=pyo.Binary)
    _serve_by(m, p, _chain(m, p, arcs))

    def off(m: pyo.ConcreteModel, i: int, j: int) -> pyo.Expression:
        return horizon * (1 - m.prev[i, j])

    def start(m: pyo.ConcreteModel, i: int, j: int) -> pyo.Expression:
        if i == ORIGIN:
            return m.s[j] >= p.origin_time - off(m, i, j)  # the robot sets off when it is free
        return m.s[j] >= m.e[i] + p.gap - off(m, i, j)  # Previous(i, j) => e_i < s_j

    def travel(m: pyo.ConcreteModel, i: int, j: int) -> pyo.Expression:
        # Previous(i, j) => e_j >= s_j + o_j + d(l^e_i, l^s_j) + d(l^s_j, l^e_j)
        d_in = p.travel_in(None if i == ORIGIN else i, j)
        assert d_in is not None
        return m.e[j] >= m.s[j] + p.operation[j] + d_in + inner(j) - off(m, i, j)

    m.previous_start = pyo.Constraint(arcs, rule=start)
    m.previous_travel = pyo.Constraint(arcs, rule=travel)
    _cooldowns(m, p)
    m.obj = pyo.Objective(expr=_objective(m, p), sense=pyo.minimize)
    return Built(model=m, arcs=arcs)
