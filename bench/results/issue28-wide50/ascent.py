"""The route bound's subgradient steps, several rules side by side, on the real tables (no search):
the gap between a known schedule's cost and the best root bound after 10, 15, 20 and 40 steps.

    python ascent.py NAME:UPPER...      # e.g. wide-50-1:26965 (the first generator, feasible=True)

Rules: ``base`` is the scheduler's before this branch (Polyak's step towards UPPER, halved when the
bound does not rise); ``patience`` halves only after that many steps without a rise; ``alpha`` adds
that share of the last direction (deflection); ``mu0`` the first step's multiplier; ``shrink`` the
factor instead of a half; ``frombest`` steps from the best penalties instead of the last."""

from __future__ import annotations

import copy
import sys

import numpy as np

from opportune.components.bench.generate import PoolGenerator
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.route_bound import RouteBound
from opportune.schemas.solve import SolveOptions


def run(p, f, up, steps, mu0=1.0, patience=1, alpha=0.0, frombest=False, shrink=0.5):  # type: ignore[no-untyped-def]
    rb = RouteBound(p, f)
    rb.build(trace=True)
    best, last = rb, rb
    lam = [float(x) for x in rb.lam]
    bestlam = lam[:]
    mu, fails, d, hist = mu0, 0, None, []
    for _ in range(steps):
        g = np.array([1 - int(c) for c in last.visits], dtype=float)
        d = g if d is None or alpha == 0 else g + alpha * d
        norm = float(d @ d)
        if norm == 0:
            break
        size = mu * max(1, up - best.root) / norm
        lam = [x + size * y for x, y in zip(bestlam if frombest else lam, d, strict=True)]
        nxt = copy.copy(last)
        nxt.lam = [round(x) for x in lam]
        nxt.build(trace=True)
        last = nxt
        if nxt.root is not None and nxt.root > best.root:
            best, bestlam, fails = nxt, lam[:], 0
        else:
            fails += 1
            if fails >= patience:
                mu, fails = mu * shrink, 0
        hist.append(best.root)
    return hist


RULES = {
    "base": {},
    "patience 2": {"patience": 2},
    "alpha .5": {"alpha": 0.5},
    "alpha .7 patience 2": {"alpha": 0.7, "patience": 2},
    "mu0 2 patience 2": {"mu0": 2.0, "patience": 2},
    "shrink .7": {"shrink": 0.7},
    "alpha .5 shrink .7": {"alpha": 0.5, "shrink": 0.7},
    "alpha .3 shrink .7": {"alpha": 0.3, "shrink": 0.7},
    "alpha .5 patience 2": {"alpha": 0.5, "patience": 2},
    "alpha .5 frombest": {"alpha": 0.5, "frombest": True},
    "alpha .5 mu0 .5": {"alpha": 0.5, "mu0": 0.5},
    "alpha .5 mu0 .25": {"alpha": 0.5, "mu0": 0.25},
}

if __name__ == "__main__":
    for arg in sys.argv[1:]:
        name, up_ = arg.split(":")
        up = int(up_)
        kind, size, seed = name.split("-")
        pool = PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
        p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(search_share=0.3))
        f = derive(p)
        for rule, kw in RULES.items():
            h = run(p, f, up, 40, **kw)
            gaps = " ".join(f"@{k} {100 * (up - h[min(k, len(h)) - 1]) / up:.2f}" for k in (10, 15, 20, 40))
            print(f"{name} {rule:22} gap % {gaps}", flush=True)
