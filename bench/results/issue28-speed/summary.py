"""Count ab.py's lines: per side, pools with a schedule, the median and largest CPU s to the first
one, the pools without, and whether any schedule failed the validator.

    python summary.py FILE...
"""

from __future__ import annotations

import statistics
import sys

for path in sys.argv[1:]:
    sides: dict[str, list[tuple[str, float | None, int]]] = {}
    with open(path) as f:
        lines = f.readlines()
    loads = [line.split("load average:")[1].strip() for line in lines if line.startswith("#")]
    for line in lines:
        if line.startswith("#") or not line.strip():
            continue
        name, side, kind, first, _cpu, bad, *_ = line.split()
        f = first.split("=")[1]
        got = None if f == "None" or "no_solution" in kind or "infeasible" in kind else float(f)
        sides.setdefault(side, []).append((name, got, int(bad.split("=")[1])))
    print(f"{path} (load {loads[0]} .. {loads[-1]})" if loads else path)
    for side, rows in sides.items():
        found = sorted(g for _, g, _ in rows if g is not None)
        miss = [n for n, g, _ in rows if g is None]
        bad = sum(b for _, _, b in rows)
        med = statistics.median(found) if found else None
        print(f"  {side:6} {len(found)}/{len(rows)} with a schedule; first: median {med}, max {max(found, default=None)};"
              f" none: {', '.join(miss) or '-'}; validator violations {bad}")
