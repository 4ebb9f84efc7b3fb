"""A table of ab.py's lines: per pool, before and after (outcome, objective, CPU s, and where not
proven the gap: how far the reply's bound is below its objective), and per file the proofs and
total CPU seconds of each side.

    python summary.py FILE.jsonl..."""

from __future__ import annotations

import json
import sys


def short(r: dict) -> str:  # type: ignore[type-arg]
    o = {"optimal": "opt", "time_limit_feasible": "feas", "infeasible": "inf"}.get(r["outcome"], r["outcome"])
    gap = ""
    if r["outcome"] != "optimal" and r["objective"] and r["bound"] is not None:
        gap = f" {100 * (r['objective'] - r['bound']) / r['objective']:4.1f}%"
    return f"{o:5} {r['objective']!s:>7} {r['cpu_s']:6.2f}s{gap:6}" + (f" BAD{r['bad']}" if r["bad"] else "")


for path in sys.argv[1:]:
    with open(path) as f:
        lines = f.read().splitlines()
    rows = [json.loads(line) for line in lines if line.startswith("{")]
    print(f"## {path}")
    print(f"{'pool':24} {'before':30} {'after':30}")
    for r in rows:
        b, a = r["before"], r["after"]
        note = ""
        if a["objective"] is not None and b["objective"] is not None and a["objective"] != b["objective"]:
            note = f"  after {100 * (a['objective'] - b['objective']) / b['objective']:+.2f} %"
        print(f"{r['pool']:24} {short(b):30} {short(a):30}{note}")
    for side in ("before", "after"):
        proven = sum(r[side]["outcome"] == "optimal" for r in rows)
        cpu = sum(r[side]["cpu_s"] for r in rows)
        print(f"# {side}: {proven}/{len(rows)} proven, {cpu:.1f} CPU s in all")
    for line in lines:
        if line.startswith("#"):
            print(line.strip())
