"""Each pool's objective at the shorter limit against the best of both, from one
`opportune bench solve --config 10s,100s` run's JSON.

    python gap.py RUN.json
"""

import json
import sys


def main() -> None:
    with open(sys.argv[1]) as f:
        records = json.load(f)["records"]
    by: dict[str, dict[str, dict]] = {}
    for r in records:
        by.setdefault(r["case"], {})[r["config"]] = r
    short, long = sorted({r["config"] for r in records}, key=lambda c: float(c.rstrip("s")))
    gaps = []
    for case, runs in by.items():
        a, b = runs[short], runs[long]
        best = min(a["objective"], b["objective"])
        gap = (a["objective"] - best) / best * 100
        gaps.append(gap)
        print(f"{case:26s} {short} {a['solution_type']:20s} {a['objective']:>8}  "
              f"{long} {b['solution_type']:20s} {b['objective']:>8} ({b['time_s']:.1f} s)  {gap:.3f} %")  # fmt: skip
    print(f"largest: {max(gaps):.3f} %, over 2 %: {sum(g > 2 for g in gaps)} of {len(gaps)}")


if __name__ == "__main__":
    main()
