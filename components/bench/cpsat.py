"""OR-Tools CP-SAT on the same model: the tool a user would otherwise pick.

The chain is CP-SAT's circuit constraint over the origin and the subtasks
(an arc back to the origin closes it); each arc literal enforces the same
implications as the MIP (the next starts after the previous ends, the
travel from the previous end location is inside the next subtask; with a
window on the service start, the robot has arrived by its latest service
start and ends no sooner than its ready time plus the operation), and the
dependencies, cool-downs, windows and objective are those of the model.
One worker, as every solver here.  Optional: ``pip install '.[bench]'``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from opportune.components.scheduler.problem import Problem
from opportune.components.scheduler.timing import cost, earliest_times


@dataclass(frozen=True)
class CpsatResult:
    solution_type: str
    objective: int | None
    bound: float | None
    order: list[int]
    solve_time_s: float


def available() -> bool:
    try:
        import ortools.sat.python.cp_model  # noqa: F401
    except ImportError:
        return False
    return True


def solve_cpsat(p: Problem, time_limit_s: float, gap: float = 0.0) -> CpsatResult:
    from ortools.sat.python import cp_model

    t0 = time.perf_counter()
    m = cp_model.CpModel()
    n = p.n
    s = [
        m.new_int_var(p.wmin[j], max(p.wmin[j], p.wmax[j] - p.operation[j] - (p.inner(j) or 0)), f"s{j}")
        for j in range(n)
    ]
    e = [
        m.new_int_var(p.wmin[j] + p.operation[j] + (p.inner(j) or 0), max(0, p.wmax[j]), f"e{j}")
        for j in range(n)
    ]
    node = lambda k: 0 if k is None else k + 1  # noqa: E731  (0 is the origin)
    arcs = []
    lits: dict[tuple[int | None, int], cp_model.IntVar] = {}
    for j in range(n):
        arcs.append((node(j), 0, m.new_bool_var(f"end{j}")))  # j is last: back to the origin
        for i in [None, *range(n)]:
            if i == j:
                continue
            t = p.travel_in(i, j)
            if t is None:
                continue
            lit = m.new_bool_var(f"x{i}_{j}")
            lits[(i, j)] = lit
            arcs.append((node(i), node(j), lit))
            if i is None:  # first after the robot's position: not before the robot is free
                m.add(s[j] >= p.origin_time).only_enforce_if(lit)
            else:
                m.add(s[j] >= e[i] + p.gap).only_enforce_if(lit)
            m.add(e[j] >= s[j] + p.operation[j] + t + (p.inner(j) or 0)).only_enforce_if(lit)
            by = p.serve_by[j] if p.serve_by else None
            if by is not None:  # a latest service start: arrived by then
                m.add(s[j] + t <= by).only_enforce_if(lit)
    if n == 0:
        return CpsatResult("optimal", 0, 0.0, [], 0.0)
    m.add_circuit(arcs)
    for j in range(n):  # a ready time: the robot waits there, the service starts no sooner
        if p.ready and p.ready[j]:
            m.add(e[j] >= p.ready[j] + p.operation[j] + (p.inner(j) or 0))
    for j in range(n):
        i = p.depends[j]
        if i is not None:
            m.add(s[j] >= e[i] + p.gap)
            if p.cooldown[j] is not None:
                m.add(e[j] - e[i] <= p.cooldown[j])
    late = []  # soft windows: p_j w_j max(0, e_j - due_j)
    for j in range(n):
        if p.late_cost and p.late_cost[j]:
            x = m.new_int_var(0, max(0, p.wmax[j] - p.due[j]), f"late{j}")
            m.add(x >= e[j] - p.due[j])
            late.append(p.priority[j] * p.late_cost[j] * x)
    m.minimize(sum(p.priority[j] * e[j] for j in range(n)) + sum(late))
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.max_time_in_seconds = max(0.01, time_limit_s - (time.perf_counter() - t0))
    solver.parameters.relative_gap_limit = gap
    solver.parameters.absolute_gap_limit = 0.999
    solver.parameters.random_seed = 0
    status = solver.solve(m)
    elapsed = time.perf_counter() - t0
    if status == cp_model.INFEASIBLE:
        return CpsatResult("infeasible", None, None, [], elapsed)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return CpsatResult(
            "time_limit_no_solution" if status == cp_model.UNKNOWN else "solver_error",
            None,
            None,
            [],
            elapsed,
        )
    succ = {i: j for (i, j), lit in lits.items() if solver.value(lit)}
    order: list[int] = []
    k = succ.get(None)
    while k is not None and len(order) <= n:
        order.append(k)
        k = succ.get(k)
    times = earliest_times(p, order)
    objective = cost(p, order, times[1]) if times is not None else int(round(solver.objective_value))
    bound = solver.best_objective_bound
    if status == cp_model.OPTIMAL:
        kind = "optimal" if objective - bound < 1 else "gap_reached"
    else:
        kind = "optimal" if objective - bound < 1 else "time_limit_feasible"
    return CpsatResult(kind, objective, bound, order, elapsed)
