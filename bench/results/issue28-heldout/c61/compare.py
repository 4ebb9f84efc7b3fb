"""Before/after of ab.py output files: pools with a schedule, median and largest first-schedule
time, the validator's findings, and each pool where the two differ markedly.

    python compare.py FILE...
"""

import re
import statistics
import sys

for path in sys.argv[1:]:
    rows: dict[str, dict[str, tuple[str, float | None, int]]] = {}
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            w = line.split()
            first = re.search(r"first=(\S+)", line)
            bad = re.search(r"bad=(\d+)", line)
            t = None if first is None or first.group(1) == "None" else float(first.group(1))
            rows.setdefault(w[0], {})[w[1]] = (w[2], t, int(bad.group(1)) if bad else -1)
    done = {n: d for n, d in rows.items() if len(d) == 2}
    print(f"== {path}: {len(done)} pools")
    for side in ("before", "after"):
        ts = [d[side][1] for d in done.values() if d[side][1] is not None]
        none = sorted(n for n, d in done.items() if d[side][1] is None)
        bad = sum(d[side][2] for d in done.values())
        med = statistics.median(ts) if ts else float("nan")
        top = max(ts) if ts else float("nan")
        print(f"  {side:6s}: {len(ts)}/{len(done)} with a schedule, first median {med:.3f} / largest {top:.3f} s,"
              f" sum {sum(ts):.2f}, bad={bad}, none: {' '.join(none) or '-'}")
    for n, d in done.items():
        b, a = d["before"][1], d["after"][1]
        if (b is None) != (a is None):
            print(f"  {n}: before {b}  after {a}  <- schedule {'lost' if a is None else 'gained'}")
        elif b is not None and a is not None and abs(a - b) > 0.1 and (a > 1.5 * b or b > 1.5 * a):
            print(f"  {n}: before {b:.3f}  after {a:.3f}")
