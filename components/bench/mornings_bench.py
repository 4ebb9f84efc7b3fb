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

from .hindsight import bound, done_names, share
from .mornings import MORNING, morning
from .mornings_options import mornings_arguments
from .mornings_suspicious import suspicious
from .play import BENCH_OPTIONS, measure, play

COLUMNS = ("done", "weighted_done", "cancelled", "cancelled_soon", "largest_repair", "broken", "suspicious")


def run_mornings(seeds: list[int], repeat: int = 2, policy: str = "slides",
                 hindsight: bool = True) -> list[dict[str, object]]:  # fmt: skip
    rows: list[dict[str, object]] = []
    for seed in seeds:
        scenario = morning(seed, MORNING)
        runs: list[dict[str, object]] = []
        played_runs = []
        for _ in range(repeat):
            t0 = time.process_time()
            played = play(scenario, BENCH_OPTIONS, policy=policy)
            found = suspicious(played)
            played_runs.append((played, measure(played)))
            runs.append({**asdict(played_runs[-1][1]), "suspicious": len(found), "why": [s.line() for s in found]})
            cpu = time.process_time() - t0
        limit = bound(scenario, done_online=[done_names(p) for p, _ in played_runs],
                      achieved=[m.weighted_done for _, m in played_runs]) if hindsight else None  # fmt: skip
        for r, (_, m) in zip(runs, played_runs, strict=True):
            r["hindsight_share"] = share(m, limit) if limit else None
        rows.append({"seed": seed, "runs": runs, "cpu_s": cpu,
                     "hindsight": asdict(limit) if limit else None})  # fmt: skip
    return rows


def table(rows: list[dict[str, object]], label: str) -> str:
    lines = [
        f"## {label}",
        "",
        "| morning | requests | refused | done | weighted share done | cancelled | within 60 s of starting "
        "| largest repair | plans broken | suspicious decisions | hindsight bound | share of it | runs agree |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    totals: dict[str, list[float]] = {c: [] for c in COLUMNS}
    for row in rows:
        runs = row["runs"]
        assert isinstance(runs, list)
        first = runs[0]
        agree = all(all(r.get(c) == first.get(c) for c in COLUMNS) for r in runs)
        for c in COLUMNS:
            totals[c] += [float(r.get(c, 0)) for r in runs]
        shown = {c: " / ".join(_fmt(r.get(c, "")) for r in runs) if not agree else _fmt(first.get(c, ""))
                 for c in COLUMNS}  # fmt: skip
        lines.append(
            f"| {row['seed']} | {first['submitted']} | {first['refused']} | {shown['done']} | "
            f"{shown['weighted_done']} | {shown['cancelled']} | {shown['cancelled_soon']} | "
            f"{shown['largest_repair']} | {shown['broken']} | {shown['suspicious']} | {_bound(row)} | "
            f"{' / '.join(_fmt(r.get('hindsight_share')) for r in runs)} | {'yes' if agree else 'no'} |"
        )
    shares = [r.get("hindsight_share") for row in rows for r in row["runs"]]  # type: ignore[attr-defined]
    lines.append(
        f"| all ({len(rows)} x {len(rows[0]['runs']) if rows else 0} runs) | | | "  # type: ignore[arg-type]
        f"{sum(totals['done']):.0f} | {statistics.mean(totals['weighted_done']):.3f} (mean) | "
        f"{sum(totals['cancelled']):.0f} | {sum(totals['cancelled_soon']):.0f} | "
        f"{max(totals['largest_repair']):.0f} (max) | {sum(totals['broken']):.0f} | {sum(totals['suspicious']):.0f} | "
        f"{_mean([_bound_of(row) for row in rows])} (mean) | "
        f"{_mean(shares)} (mean) | |"
    )
    return "\n".join(lines)


def _bound_of(row: dict[str, object]) -> float | None:
    b = row.get("hindsight")
    return b["weighted_done"] if isinstance(b, dict) else None


def _bound(row: dict[str, object]) -> str:
    b = _bound_of(row)
    return "" if b is None else f"{b:.3f}"


def _mean(xs: list[object]) -> str:
    vals = [float(x) for x in xs if isinstance(x, int | float)]
    return f"{statistics.mean(vals):.3f}" if vals else ""


def _fmt(x: object) -> str:
    if x is None:
        return ""
    return f"{x:.3f}" if isinstance(x, float) else str(x)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="opportune bench mornings", description=__doc__)
    mornings_arguments(ap)
    return run(ap.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    from opportune.components.task.repair import POLICIES  # the task layer's: what this tree knows

    seeds = _seeds(args.seeds)
    policy = getattr(args, "policy", "slides")
    if policy not in POLICIES:  # said before any morning is played, not a KeyError out of the first
        print(f"error: --policy: unknown policy {policy!r} (known: {', '.join(POLICIES)})", file=sys.stderr)
        return 2
    rows = run_mornings(seeds, args.repeat, policy, not getattr(args, "no_hindsight", False))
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
