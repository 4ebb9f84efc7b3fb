"""Before and after, pool by pool, with the scheduler's time limit in CPU seconds.

    python ab.py BEFORE_COMPONENTS LIMIT NAME...     # e.g. /tmp/before/components 2 day-200-0 chains-200-0

BEFORE_COMPONENTS is a copy of another commit's components/ (``git archive COMMIT components | tar -x
-C /tmp/before``); "after" is the installed tree.  Two workers, one per side, each solve in turn
(never two at once); each line: the pool, the side, the outcome, when the first schedule was
found (CPU s), the CPU seconds, how many violations the independent validator found, the
method.  ``uptime`` is printed at the start, every 12 pools and at the end.  A pool name is
``day-200-3`` (the second generator, `--set routes`), ``tsptw:dumas-n20w20.001`` (a TSPTW
instance, as the bench names it: ``tsptw:dumas-full-n20w20.002`` one of the full sets), or ``gen:wide-50-2`` (the first generator, `--set wide` and
`--set large`)."""

from __future__ import annotations

import subprocess
import sys


def worker(components: str, limit: float) -> None:
    import time

    if components != "-":
        import opportune.components as c

        c.__path__.insert(0, components)  # every subpackage from the other tree
    time.perf_counter = time.process_time  # the load does not count
    from opportune.components.bench.routes import RouteGenerator
    from opportune.components.scheduler import plan
    from opportune.components.verify.validator import validate_reply
    from opportune.schemas.solve import SolveOptions, entries_of

    gen = RouteGenerator()
    for line in sys.stdin:
        name = line.strip()
        pool = _pool(gen, name)
        t0 = time.process_time()
        reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s,
                     SolveOptions(time_limit_s=limit, search_share=0.3))  # fmt: skip
        el = time.process_time() - t0
        bad = len(validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply)) if entries_of(reply) else 0
        first = getattr(reply, "first_schedule_s", None)
        print(f"{reply.solution_type} first={first} cpu={el:.2f} bad={bad} {reply.method}", flush=True)


def _pool(gen, name: str):  # type: ignore[no-untyped-def]
    if name.startswith("tsptw:"):  # tsptw:FAMILY-NAME, as the bench names it
        from opportune.components.bench import tsptw

        family = name[6:].split("-n", 1)[0]  # dumas, or dumas-full (every instance of the set)
        for inst in tsptw.instances([family]):
            if f"{inst.family}-{inst.name}" == name[6:]:
                return tsptw.convert(inst).pool
        raise SystemExit(f"{name}: no such instance kept")
    if name.startswith("gen:"):  # gen:KIND-SIZE-SEED: the first generator (--set wide, large)
        from opportune.components.bench.generate import PoolGenerator

        kind, size, seed = name[4:].split("-")
        return PoolGenerator().pool(int(size), int(seed), kind, feasible=True)
    kind, size, seed = name.split("-")
    return gen.pool(int(size), int(seed), kind)


def main() -> None:
    before, limit, names = sys.argv[1], sys.argv[2], sys.argv[3:]
    me = [sys.executable, __file__, "--worker"]
    sides = {"before": subprocess.Popen([*me, before, limit], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True),
             "after": subprocess.Popen([*me, "-", limit], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)}
    for i, name in enumerate(names):
        if i % 12 == 0:
            print("#", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
        for side, proc in sides.items():
            assert proc.stdin is not None and proc.stdout is not None
            proc.stdin.write(name + "\n")
            proc.stdin.flush()
            print(name, side, proc.stdout.readline().strip(), flush=True)
    print("#", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    for proc in sides.values():
        assert proc.stdin is not None
        proc.stdin.close()
        proc.wait()


if __name__ == "__main__":
    if sys.argv[1] == "--worker":
        worker(sys.argv[2], float(sys.argv[3]))
    else:
        main()
