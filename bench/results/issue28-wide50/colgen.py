"""The route bound's best penalties, found exactly: column generation over its relaxed chains.

    python colgen.py NAME:UPPER...     # e.g. wide-50-1:26965 (the first generator, feasible=True)

The root bound with penalties ``lam`` is a Lagrangian bound: its best over all penalties is the
value of a linear programme over the relaxed chains (choose a mix of chains, weights summing to
one, that visits each subtask once in all; a chain costs its visits' end costs).  That programme is
solved here by column generation (HiGHS): its duals are the next penalties, the table built with
them (the scheduler's own ``RouteBound``, penalties rounded) gives the cheapest chain at those
prices as a new column.  Every table's root bound is a valid lower bound; the restricted
programme's value is at least the programme's, so when the two meet, no penalties whatever can
raise the bound further: the figure is this relaxation's ceiling, not a step rule's.

The columns to start with: each of the scheduler's 20 tuning steps' chains, and the schedule of
cost UPPER (it visits each subtask once).  The duals are smoothed towards the best penalties so far
(Wentges: 0.7 of the centre), without which the first hundred rounds' duals swing far and their
tables' bounds are useless.  Run with the project's venv, from the repository's root.
"""

from __future__ import annotations

import sys
import time

import highspy
import numpy as np

from opportune.components.bench.generate import PoolGenerator
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.route_bound import INF, RouteBound, Tuner
from opportune.schemas.solve import SolveOptions

SMOOTH = 0.7  # the share of the best penalties so far in the next ones
ROUNDS = 400


def gap(up: int, v: float) -> str:
    return f"{100 * (up - v) / up:.2f} %"


def ceiling(name: str, up: int) -> None:
    kind, size, seed = name.split("-")
    pool = PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(search_share=0.3))
    f = derive(p)
    n = p.n
    t0 = time.process_time()
    tuner = Tuner(p, f, 1e9, 20)
    tuner.first()
    chains = [tuner.last]
    while not tuner.done:
        tuner.step(up)
        chains.append(tuner.last)
    assert tuner.best is not None and tuner.best.root is not None
    best, centre = tuner.best.root, np.array(tuner.best.lam, dtype=float)
    print(f"{name} the scheduler's 20 steps: {gap(up, best)} in {time.process_time() - t0:.1f} CPU s", flush=True)

    lp = highspy.Highs()
    lp.setOptionValue("output_flag", False)
    for _ in range(n + 1):  # a row per subtask (visited once in all), and the weights' sum
        lp.addRow(1.0, 1.0, 0, np.array([], dtype=np.int32), np.array([], dtype=float))

    def column(cost: float, visits: np.ndarray) -> None:
        at = np.flatnonzero(visits)
        lp.addCol(cost, 0.0, highspy.kHighsInf, len(at) + 1, np.append(at, n).astype(np.int32),
                  np.append(visits[at].astype(float), 1.0))  # fmt: skip

    column(float(up), np.ones(n))
    for c in chains:
        if c.visits is not None and c.root is not None and c.root < INF:
            column(c.root - sum(c.lam) + float(np.dot(c.visits, c.lam)), c.visits)
    template = tuner.best
    t0 = time.process_time()
    value = float(up)
    for r in range(ROUNDS):
        lp.run()
        value = lp.getInfo().objective_function_value
        duals = np.array(lp.getSolution().row_dual)
        table = RouteBound.__new__(RouteBound)
        table.__dict__.update(template.__dict__)  # the same timing tables, other penalties
        table.lam = [round(x) for x in SMOOTH * centre + (1 - SMOOTH) * duals[:n]]
        root = table.build(trace=True)
        if table.visits is None or root >= INF:  # penalties too large for the table's integers
            centre = (centre + np.array(tuner.best.lam)) / 2
            continue
        if root > best:
            best, centre = root, np.array(table.lam, dtype=float)
        cost = root - sum(table.lam) + float(np.dot(table.visits, table.lam))
        if r % 50 == 0:
            print(f"  round {r}: programme {gap(up, value)}, best bound {gap(up, best)}, "
                  f"{time.process_time() - t0:.1f} CPU s", flush=True)  # fmt: skip
        if value - best < 0.5:
            break
        column(cost, table.visits)
    print(f"{name} ceiling: no penalties bring the bound nearer than {gap(up, value)} below UPPER "
          f"(best found {gap(up, best)}; {time.process_time() - t0:.1f} CPU s)", flush=True)  # fmt: skip


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        pool_name, upper = arg.split(":")
        ceiling(pool_name, int(upper))
