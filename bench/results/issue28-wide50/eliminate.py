"""How much of the route bound's table can a proof ever need?  State elimination, measured.

    python eliminate.py NAME:UPPER...     # e.g. wide-50-1:26965 (the first generator, feasible=True)

A state of the table (a subtask ended at a time) at depth ``k`` (``k`` visits made, ``n - k``
left) matters to a proof only if some relaxed chain through it costs less than UPPER, the best
schedule's cost.  The cheapest such chain costs at least ``F[k][s] + V[n-k][s] + sum(lam)``:
``V`` the table's own backward values, ``F`` the same relaxation run forward from the robot's
origin (here without the rule against ``i, j, i``, so ``F`` is lower still and the test keeps
more states than it must).  A state whose figure is UPPER or more can be dropped from the table
at that depth, and from every search node there (Tanaka et al.'s successive sublimation does
this before adding memory to its states).  What is left says what remembering more subtasks per
state (ng-routes of 8 or more, the relaxation's missing elementarity) would cost on the states a
proof needs instead of on all of them.  The penalties: the scheduler's tuning, 40 steps.
Run with the project's venv, from the repository's root.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from opportune.components.bench.generate import PoolGenerator
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.route_bound import INF, tuned
from opportune.schemas.solve import SolveOptions

BIG = np.int64(1) << 40


def measure(name: str, up: int) -> None:
    kind, size, seed = name.split("-")
    pool = PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(search_share=0.3))
    f = derive(p)
    n = p.n
    t0 = time.process_time()
    rb = tuned(p, f, up, 1e9, steps=40)
    assert rb is not None and rb.root is not None
    lam = np.array(rb.lam, dtype=np.int64)
    rows = rb.rows
    price = rb.cost.astype(np.int64).copy()
    visited = rb.row_j < n
    price[:-1][visited] -= lam[rb.row_j[visited]]
    price = np.where(price >= INF, BIG, price)
    flat = rb.flat.astype(np.int64)  # (rows, n): the successor state, ``rows`` where none
    total_lam = int(lam.sum())
    print(f"{name}: n {n}, {rows} states, root bound {rb.root} ({100 * (up - rb.root) / up:.2f} % below {up}), "
          f"tables {time.process_time() - t0:.1f} CPU s", flush=True)
    forward = np.full(rows + 1, BIG, dtype=np.int64)
    forward[rb.origin_row] = 0
    kept_any = np.zeros(rows, dtype=bool)
    pairs = kept = 0
    for k in range(1, n + 1):
        reach = np.flatnonzero(forward[:rows] < BIG)
        to = flat[reach].ravel()
        via = (forward[reach][:, None] + price[flat[reach]]).ravel()
        nxt = np.full(rows + 1, BIG, dtype=np.int64)
        np.minimum.at(nxt, to, via)
        nxt[rows] = BIG
        back = np.array(rb.V[n - k], dtype=np.int64)
        both = (nxt[:rows] < BIG // 2) & (back < INF // 2)
        through = nxt[:rows] + back + total_lam
        alive = both & (through < up)
        pairs += int(both.sum())
        kept += int(alive.sum())
        kept_any |= alive
        # the forward values of dropped states are dropped too: no proof goes on from them
        forward = np.where(np.append(alive, False), nxt, BIG)
        if k in (1, n // 4, n // 2, 3 * n // 4, n):
            print(f"  depth {k:2d}: {int(both.sum()):7d} states reached both ways, {int(alive.sum()):6d} "
                  f"({100 * alive.sum() / max(1, both.sum()):.1f} %) below {up}", flush=True)
    print(f"  in all: {kept} of {pairs} (depth, state) pairs kept ({100 * kept / max(1, pairs):.2f} %); "
          f"{int(kept_any.sum())} of {rows} states kept at some depth ({100 * kept_any.sum() / rows:.1f} %); "
          f"{time.process_time() - t0:.1f} CPU s", flush=True)


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        name, up = arg.split(":")
        measure(name, int(up))
