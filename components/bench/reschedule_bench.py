"""``opportune bench reschedule``: one task added to a solved pool.

A planted pool is generated with one task more than the base; that task is
held back, the base is solved, then the task arrives and the pool is
solved again with the previous schedule as the start (what the task layer
does).  Reported: the time to the new proven optimum, and its distribution.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

from opportune.components.scheduler import plan
from opportune.components.verify.validator import validate_reply
from opportune.schemas.solve import Optimal, SolveOptions, entries_of

from .generate import PoolGenerator


def run_reschedule(size: int, pools: int, kinds: list[str], out: Path) -> int:
    gen = PoolGenerator()
    out.mkdir(parents=True, exist_ok=True)
    lines, records = [], []
    for kind in kinds:
        times, proven = [], 0
        for seed in range(pools):
            full = gen.pool(size + 2, seed, kind)  # type: ignore[arg-type]
            last = full.subtasks[-1].task_id
            base = [s for s in full.subtasks if s.task_id != last]
            first = plan(base, full.map, full.state, 0, SolveOptions())
            hint = [e.subtask_id for e in entries_of(first)]
            t0 = time.perf_counter()
            again = plan(full.subtasks, full.map, full.state, 0, SolveOptions(), hint=hint)
            dt = time.perf_counter() - t0
            bad = validate_reply(full.subtasks, full.map, full.state, 0, again) if entries_of(again) else []
            if bad:
                print(f"{full.name}: the validator rejects the new schedule: {bad[:2]}", file=sys.stderr)
                return 1
            times.append(dt)
            proven += isinstance(again, Optimal)
            records.append(
                {
                    "class": kind,
                    "pool": full.name,
                    "base": len(base),
                    "after": len(full.subtasks),
                    "time_s": dt,
                    "solution_type": again.solution_type,
                    "method": again.method,
                }
            )
            print(
                f"[reschedule {kind}] {seed + 1}/{pools} {len(base)} -> {len(full.subtasks)} subtasks: {again.solution_type} by {again.method} in {dt:.3f} s",
                file=sys.stderr,
                flush=True,
            )
        q = statistics.quantiles(times, n=10)
        lines.append(
            f"| {kind} | {pools} | {proven}/{pools} | {statistics.median(times):.3f} | {q[-1]:.3f} | {max(times):.3f} |"
        )
    text = (
        "| class | pools | proven optimal | median s | p90 s | max s |\n|---|---|---|---|---|---|\n"
        + "\n".join(lines)
        + "\n"
    )
    print(
        f"One task added to a solved pool of about {size} subtasks, previous schedule as the start:\n\n{text}"
    )
    command = " ".join(["opportune", *sys.argv[1:]]) if sys.argv[1:3] == ["bench", "reschedule"] else ""
    header = f"Made by `{command}`\n\n" if command else ""
    (out / f"reschedule-{size}.md").write_text(header + text, encoding="utf-8")
    (out / f"reschedule-{size}.json").write_text(json.dumps(records, indent=1), encoding="utf-8")
    return 0
