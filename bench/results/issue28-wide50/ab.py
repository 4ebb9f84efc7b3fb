"""The scheduler before and after, interleaved pool by pool, the time limit in CPU seconds.

    python ab.py BEFORE_COMPONENTS AFTER_COMPONENTS LIMIT NAME...

Each side is a copy of a commit's components/ (``git archive COMMIT components | tar -x -C DIR``),
run in a worker process of its own; per pool the before side solves, then the after side (never two
at once), so both see the same load.  The clock the scheduler reads is the process's CPU time, so
the load does not count.  A name is ``gen:wide-30-3`` (the first generator: --set wide, large,
office), ``day-30-0`` / ``chains-50-1`` (the second, --set routes) or ``tsptw:dumas-n20w20.001`` (a
kept TSPTW instance, as the bench names it).  A copy of issue28-search-speed/ab.py with the TSPTW names.  Each line: the pool, then per
side the outcome, the objective, the bound, CPU seconds, violations the independent validator found,
and the method; ``uptime`` at the start, every 12 pools and at the end."""

from __future__ import annotations

import json
import subprocess
import sys


def worker(components: str, limit: float) -> None:
    import time

    import opportune.components as c

    c.__path__.insert(0, components)  # every subpackage from that tree
    time.perf_counter = time.process_time  # the load does not count
    from opportune.components.bench.generate import PoolGenerator
    from opportune.components.bench.routes import RouteGenerator
    from opportune.components.scheduler import plan
    from opportune.components.verify.validator import validate_reply
    from opportune.schemas.solve import SolveOptions, entries_of

    for line in sys.stdin:
        name = line.strip()
        if name.startswith("tsptw:"):  # tsptw:FAMILY-NAME, as the bench names it
            from opportune.components.bench import tsptw

            pool = next(tsptw.convert(i).pool for i in tsptw.instances() if f"tsptw:{i.family}-{i.name}" == name)
        elif name.startswith("gen:"):
            kind, size, seed = name[4:].split("-")
            pool = PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
        else:
            kind, size, seed = name.split("-")
            pool = RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]
        t0 = time.process_time()
        reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s,
                     SolveOptions(time_limit_s=limit, search_share=0.3))  # fmt: skip
        el = time.process_time() - t0
        bad = len(validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply)) if entries_of(reply) else 0
        print(json.dumps({"outcome": reply.solution_type, "objective": getattr(reply, "objective", None),
                          "bound": getattr(reply, "bound", None), "cpu_s": round(el, 3), "bad": bad,
                          "method": getattr(reply, "method", None)}), flush=True)  # fmt: skip


def main() -> None:
    before, after, limit, names = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
    me = [sys.executable, __file__, "--worker"]
    sides = {side: subprocess.Popen([*me, d, limit], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for side, d in (("before", before), ("after", after))}  # fmt: skip

    def uptime() -> None:
        print("#", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)

    uptime()
    for k, name in enumerate(names):
        row: dict[str, object] = {"pool": name}
        for side, proc in sides.items():
            assert proc.stdin is not None and proc.stdout is not None
            proc.stdin.write(name + "\n")
            proc.stdin.flush()
            row[side] = json.loads(proc.stdout.readline())
        print(json.dumps(row), flush=True)
        if k % 12 == 11:
            uptime()
    uptime()
    for proc in sides.values():
        assert proc.stdin is not None
        proc.stdin.close()
        proc.wait()


if __name__ == "__main__":
    if sys.argv[1] == "--worker":
        worker(sys.argv[2], float(sys.argv[3]))
    else:
        main()
