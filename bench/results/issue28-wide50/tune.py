"""The route bound's tuning alone on one pool: the root bound after each subgradient step, and
each table's CPU seconds, against a known schedule's cost (the best of a 10 s solve, or UPPER).

    python tune.py STEPS NAME[:UPPER]...
"""

from __future__ import annotations

import sys
import time

time.perf_counter = time.process_time  # the load does not count

from opportune.components.bench.generate import PoolGenerator  # noqa: E402
from opportune.components.scheduler import route_bound  # noqa: E402
from opportune.components.scheduler.preprocess import derive  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402


def main() -> None:
    steps = int(sys.argv[1])
    for arg in sys.argv[2:]:
        name, _, up = arg.partition(":")
        kind, size, seed = name.split("-")
        pool = PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
        p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(search_share=0.3))
        f = derive(p)
        upper = int(up) if up else None
        tuner = route_bound.Tuner(p, f, 1e9, steps)
        t = time.process_time()
        rb = tuner.first()
        print(name, "states", route_bound.RouteBound.states(f), "first", rb.root, f"{tuner.took:.3f}s", flush=True)
        k = 0
        while not tuner.done:
            tuner.step(upper)
            k += 1
            assert tuner.best is not None
            gap = f" gap {100 * (upper - tuner.best.root) / upper:.2f} %" if upper else ""
            print(f"  step {k} root {tuner.last.root} best {tuner.best.root}{gap} {tuner.took:.3f}s mu {tuner.mu:.4f}", flush=True)
        print(name, "done", f"{time.process_time() - t:.2f}s", flush=True)


if __name__ == "__main__":
    main()
