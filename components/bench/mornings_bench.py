"""``opportune bench mornings``: seeded random mornings (mornings.py) played in
process (play.py), each run twice, one row per morning: what a user of the
robot would judge it by (tasks done, the priority-weighted share done,
cancellations, tasks cancelled within a minute of starting, the most tasks one
repair cancelled, plans that broke with nothing new but time).

Runs on any code with the same pure cores: ``python -m
opportune.components.bench.mornings_bench`` is how the figures of an older
tree are taken for comparison (bench/README.md).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import asdict

from .mornings import MORNING, morning
from .mornings_options import mornings_arguments
from .play import BENCH_OPTIONS, Measures, measure, play

COLUMNS = ("done", "weighted_done", "cancelled", "cancelled_soon", "largest_repair", "broken")


def run_mornings(seeds: list[int], repeat: int = 2) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for seed in seeds:
        scenario = morning(seed, MORNING)
        runs: list[Measures] = []
        for _ in range(repeat):
            t0 = time.process_time()
            runs.append(measure(play(scenario, BENCH_OPTIONS)))
            cpu = time.process_time() - t0
        rows.append({"seed": seed, "runs": [asdict(m) for m in runs], "cpu_s": cpu})
    return rows


def table(rows: list[dict[str, object]], label: str) -> str:
    lines = [
        f"## {label}",
        "",
        "| morning | requests | refused | done | weighted share done | cancelled | within 60 s of starting "
        "| largest repair | plans broken | runs agree |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    totals: dict[str, list[float]] = {c: [] for c in COLUMNS}
    for row in rows:
        runs = row["runs"]
        assert isinstance(runs, list)
        first = runs[0]
        agree = all(all(r[c] == first[c] for c in COLUMNS) for r in runs)
        for c in COLUMNS:
            totals[c] += [float(r[c]) for r in runs]
        shown = {c: " / ".join(_fmt(r[c]) for r in runs) if not agree else _fmt(first[c]) for c in COLUMNS}
        lines.append(
            f"| {row['seed']} | {first['submitted']} | {first['refused']} | {shown['done']} | "
            f"{shown['weighted_done']} | {shown['cancelled']} | {shown['cancelled_soon']} | "
            f"{shown['largest_repair']} | {shown['broken']} | {'yes' if agree else 'no'} |"
        )
    lines.append(
        f"| all ({len(rows)} x {len(rows[0]['runs']) if rows else 0} runs) | | | "  # type: ignore[arg-type]
        f"{sum(totals['done']):.0f} | {statistics.mean(totals['weighted_done']):.3f} (mean) | "
        f"{sum(totals['cancelled']):.0f} | {sum(totals['cancelled_soon']):.0f} | "
        f"{max(totals['largest_repair']):.0f} (max) | {sum(totals['broken']):.0f} | |"
    )
    return "\n".join(lines)


def _fmt(x: object) -> str:
    return f"{x:.3f}" if isinstance(x, float) else str(x)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="opportune bench mornings", description=__doc__)
    mornings_arguments(ap)
    return run(ap.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    seeds = _seeds(args.seeds)
    rows = run_mornings(seeds, args.repeat)
    print(table(rows, args.label))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"label": args.label, "rows": rows}, indent=1))
    return 0


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-", 1)
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",") if x.strip()]


if __name__ == "__main__":
    sys.exit(main())
