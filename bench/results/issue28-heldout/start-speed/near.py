"""ab.py's output with each pool run several times: every run's first schedule (CPU s) per pool and side.

    python near.py FILE..."""

import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

runs: dict[tuple[str, str], list[float | None]] = defaultdict(list)
loads = []
for path in sys.argv[1:]:
    for line in Path(path).read_text().splitlines():
        if line.startswith("#"):
            loads.append(float(re.search(r"load average: ([\d.]+)", line).group(1)))  # type: ignore[union-attr]
            continue
        w = line.split()
        first = re.search(r"first=(\S+)", line).group(1)  # type: ignore[union-attr]
        bad = int(re.search(r"bad=(\d+)", line).group(1))  # type: ignore[union-attr]
        assert bad == 0, line
        runs[w[0], w[1]].append(None if first == "None" else float(first))
print(f"load (1 min) {min(loads):.1f}-{max(loads):.1f}; every schedule checked by the validator: bad=0")
for pool in dict.fromkeys(p for p, _ in runs):
    cells = []
    for side in ("before", "after"):
        ts = runs[pool, side]
        got = [t for t in ts if t is not None]
        med = f"median {statistics.median(got):.2f}" if got else ""
        cells.append(f"{side}: {len(got)}/{len(ts)} {med} ({' '.join('none' if t is None else f'{t:.2f}' for t in ts)})")
    print(f"{pool:15s} " + " | ".join(cells))
