"""The feasibility search alone (seed 0, from the scheduler's starts) on each pool, in CPU seconds,
and the way it went: every order it adopted, hashed in turn, so two trees' searches can be
compared step for step (the same hash: the same orders adopted in the same sequence).

    COMP=/tmp/main/components python path.py BUDGET NAME...   # another tree's components/
    TRACE=DIR python path.py ...                               # also each adoption's hash and score, a file per pool

Each line: the pool, FOUND or none, the CPU seconds, the Mender's construction's, shakes, adoptions,
the sequence's hash, a hash of the order found.  Pool names as ../../issue28-speed/ab.py's."""

import hashlib
import os
import sys
import time
from pathlib import Path

if os.environ.get("COMP"):
    import opportune.components as c

    c.__path__.insert(0, os.environ["COMP"])
time.perf_counter = time.process_time  # the load does not count
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "issue28-speed"))
from ab import _pool  # noqa: E402

from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler import feasible, heuristic  # noqa: E402
from opportune.components.scheduler.preprocess import derive  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

adopt = feasible.Mender._adopt
way: dict = {}


def adopting(self, order):  # type: ignore[no-untyped-def]
    way["h"].update(bytes(str(order), "ascii"))
    way["seq"].append(f"{way['h'].hexdigest()[:8]} {self.score}")
    return adopt(self, order)


feasible.Mender._adopt = adopting  # type: ignore[method-assign]
budget = float(sys.argv[1])
for name in sys.argv[2:]:
    pool = _pool(RouteGenerator(), name)
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=budget))
    starts = heuristic.closest_orders(p, derive(p))
    way.update(h=hashlib.sha1(), seq=[])
    t0 = time.process_time()
    m = feasible.Mender(p, starts)
    t1 = time.process_time()
    got = None
    while got is None and time.process_time() - t0 < budget:
        got = m.run(time.process_time() + 0.1)  # in slices, as the scheduler runs it
    t2 = time.process_time()
    res = f"FOUND {t2 - t0:.3f}" if got else f"none {t2 - t0:.3f}"
    print(name, res, f"init={t1 - t0:.3f}", m.shakes, len(way["seq"]), way["h"].hexdigest()[:10],
          hash(tuple(got or ())) % 10**6, flush=True)  # fmt: skip
    if os.environ.get("TRACE"):
        os.makedirs(os.environ["TRACE"], exist_ok=True)
        Path(os.environ["TRACE"], name.replace(":", "_")).write_text("\n".join(way["seq"]))
