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

from .problem import Problem

ORIGIN = -1


@dataclass
class Built:
    model: pyo.ConcreteModel
    arcs: list[tuple[int, int]]


def _ancestors(p: Problem) -> list[set[int]]:
    """Subtasks each one transitively depends on (they must come before it)."""
    out: list[set[int]] = []
    for j in range(p.n):
        seen: set[int] = set()
        k = p.depends[j]
        while k is not None and k not in seen:
            seen.add(k)
            k = p.depends[k]
        out.append(seen)
    return out


def arcs_opportune(p: Problem) -> list[tuple[int, int]]:
    anc = _ancestors(p)
    ee = [max(p.wmin[i], p.origin_time) + p.min_duration(i) for i in range(p.n)]
    arcs: list[tuple[int, int]] = []
    for j in range(p.n):
        if p.travel_in(None, j) is not None and p.depends[j] is None:
            arcs.append((ORIGIN, j))
        for i in range(p.n):
            if i == j or j in anc[i]:
                continue
            t = p.travel_in(i, j)
            if t is None:
                continue
            # i right before j: j cannot end before i's earliest end + gap + travel + duration
            if ee[i] + p.gap + t + p.min_duration(j) > p.wmax[j]:
                continue
            arcs.append((i, j))
    return arcs


def arcs_paper(p: Problem) -> list[tuple[int, int]]:
    arcs = [(ORIGIN, j) for j in range(p.n) if p.travel_in(None, j) is not None]
    arcs += [(i, j) for j in range(p.n) for i in range(p.n) if i != j and p.travel_in(i, j) is not None]
    return arcs


def build(p: Problem, formulation: str) -> Built:
    tight = formulation == "opportune"
    arcs = arcs_opportune(p) if tight else arcs_paper(p)
    n = range(p.n)
    m = pyo.ConcreteModel(name=f"opportune-{formulation}")
    horizon = max([*p.wmax, p.origin_time]) + p.gap + 1

    def inner(i: int) -> int:
        return p.inner(i) or 0

    def s_bounds(_m: pyo.ConcreteModel, i: int) -> tuple[int, int]:
        lo = max(p.wmin[i], p.origin_time) if tight else p.wmin[i]
        return lo, p.wmax[i] - p.operation[i] - inner(i)

    def e_bounds(_m: pyo.ConcreteModel, i: int) -> tuple[int, int]:
        lo = p.wmin[i] + p.operation[i] + inner(i)
        if tight:
            lo = max(lo, max(p.wmin[i], p.origin_time) + p.min_duration(i))
        return lo, p.wmax[i]

    m.s = pyo.Var(n, domain=pyo.Integers, bounds=s_bounds)
    m.e = pyo.Var(n, domain=pyo.Integers, bounds=e_bounds)
    m.prev = pyo.Var(arcs, domain=pyo.Binary)
    m.c = pyo.ConstraintList()

    into: dict[int, list[tuple[int, int]]] = {j: [] for j in n}
    out_of: dict[int, list[tuple[int, int]]] = {i: [] for i in [ORIGIN, *n]}
    for a in arcs:
        out_of[a[0]].append(a)
        into[a[1]].append(a)

    # the chain: one predecessor each, at most one successor, the origin leads
    for j in n:
        m.c.add(sum(m.prev[a] for a in into[j]) == 1)
    for i in n:
        if out_of[i]:
            m.c.add(sum(m.prev[a] for a in out_of[i]) <= 1)
    if p.n:
        m.c.add(sum(m.prev[a] for a in out_of[ORIGIN]) == 1)

    for i, j in arcs:
        travel = p.travel_in(None if i == ORIGIN else i, j)
        assert travel is not None
        if i == ORIGIN:
            # the robot sets off from its origin when it is free
            if not tight:
                m.c.add(m.s[j] >= p.origin_time - horizon * (1 - m.prev[i, j]))
                m.c.add(m.e[j] >= m.s[j] + p.operation[j] + travel + inner(j) - horizon * (1 - m.prev[i, j]))
            continue
        # Previous(i, j) => s_j >= e_i + gap
        big_m = (p.wmax[i] + p.gap - max(p.wmin[j], p.origin_time)) if tight else horizon
        if big_m > 0:
            m.c.add(m.s[j] >= m.e[i] + p.gap - big_m * (1 - m.prev[i, j]))
        if not tight:
            # Previous(i, j) => e_j >= s_j + o_j + d(l^e_i, l^s_j) + d(l^s_j, l^e_j)
            m.c.add(m.e[j] >= m.s[j] + p.operation[j] + travel + inner(j) - horizon * (1 - m.prev[i, j]))
    if tight:
        # exactly one predecessor, so the travel into j is a sum over its arcs
        for j in n:
            travel_in = sum(
                (p.travel_in(None if a[0] == ORIGIN else a[0], j) or 0) * m.prev[a] for a in into[j]
            )
            m.c.add(m.e[j] >= m.s[j] + p.operation[j] + inner(j) + travel_in)

    for j in n:
        i = p.depends[j]
        if i is not None:
            m.c.add(m.s[j] >= m.e[i] + p.gap)  # Depends(j, i) => e_i < s_j
            if p.cooldown[j] is not None:
                m.c.add(m.e[j] - m.e[i] <= p.cooldown[j])  # Depends(j, i) => c_j >= e_j - e_i

    m.obj = pyo.Objective(expr=sum(p.priority[j] * m.e[j] for j in n), sense=pyo.minimize)
    return Built(model=m, arcs=arcs)
