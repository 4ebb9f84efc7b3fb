"""The feasibility search alone, from the starts the scheduler gives it, before and after,
interleaved pool by pool (one worker per side, one search at a time):

    python search_alone.py BEFORE_COMPONENTS REPEAT NAME...   # e.g. /tmp/before/components 1 day-200-0

Each line: the pool, per side whether a schedule was found and the least CPU seconds of REPEAT
runs (no limit but 30 s), and whether both found the same order (the changes keep the search's
way: the same moves, the same order, in less time)."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time


def worker(components: str, repeat: int) -> None:
    if components != "-":
        import opportune.components as c

        c.__path__.insert(0, components)
    from opportune.components.bench.routes import RouteGenerator
    from opportune.components.scheduler import feasible, plan, solve
    from opportune.components.scheduler.timing import earliest_times
    from opportune.schemas.solve import SolveOptions

    real = feasible.Mender
    caught: list = []  # type: ignore[type-arg]

    class Caught(Exception):
        pass

    class Spy:  # the scheduler's call, caught: the problem and the starts it gives the search
        def __init__(self, p, orders, seed=0):  # type: ignore[no-untyped-def]
            caught.append((p, [list(o) for o in orders]))
            raise Caught

    solve.feasible = type("M", (), {"Mender": Spy})  # type: ignore[assignment]
    gen = RouteGenerator()
    for line in sys.stdin:
        kind, size, seed = line.strip().split("-")
        pool = gen.pool(int(size), int(seed), kind)  # type: ignore[arg-type]
        caught.clear()
        with contextlib.suppress(Caught):
            plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=10, search_share=0.3))
        if not caught:
            print("none-needed cpu=0 -", flush=True)
            continue
        p, orders = caught[0]
        least = None
        for _ in range(repeat):
            t = time.process_time()
            got = real(p, orders).run(time.perf_counter() + 30)
            el = time.process_time() - t
            least = el if least is None else min(least, el)
        ok = got is not None and earliest_times(p, got) is not None
        print("found" if ok else "NONE", f"cpu={least:.3f}", hash(tuple(got or ())), flush=True)


def main() -> None:
    before, repeat, names = sys.argv[1], sys.argv[2], sys.argv[3:]
    me = [sys.executable, __file__, "--worker"]
    sides = {"before": subprocess.Popen([*me, before, repeat], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True),
             "after": subprocess.Popen([*me, "-", repeat], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)}
    total = {"before": 0.0, "after": 0.0}
    print("#", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    for name in names:
        out = []
        for side, proc in sides.items():
            assert proc.stdin is not None and proc.stdout is not None
            proc.stdin.write(name + "\n")
            proc.stdin.flush()
            out.append(proc.stdout.readline().split())
            total[side] += float(out[-1][1].split("=")[1])
        same = "same order" if out[0][2] == out[1][2] else "ORDER DIFFERS"
        print(name, "before", *out[0][:2], "after", *out[1][:2], same, flush=True)
    print(f"# total cpu before {total['before']:.2f} after {total['after']:.2f}")
    print("#", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    for proc in sides.values():
        assert proc.stdin is not None
        proc.stdin.close()
        proc.wait()


if __name__ == "__main__":
    if sys.argv[1] == "--worker":
        worker(sys.argv[2], int(sys.argv[3]))
    else:
        main()
