"""``opportune bench policies``: the repair policies side by side on the same
seeded random missions (mornings.py), played in process through the pure cores
(play.py: user layer, task layer with its monitor and the policy, scheduler,
simulated robot; no Zenoh).

Policies: ``slides`` (the reference, policy.py), ``cancel-lowest``,
``never-interrupt``, ``greedy`` (baselines.py) and ``weighed`` (the improved
one, task/weighed.py).  Per policy, over the missions, the mean and standard
deviation of: the priority-weighted share of tasks done; ``sum p_i e_i`` of the
tasks done (minutes from each request to its end); tasks cancelled;
interruptions; operation time lost to interruptions; the share of the
schedule that moved per reschedule; the CPU time spent solving; and, against
the slides' policy on the same missions, how often each policy did better or
worse in weighted share.  Results: bench/results/policies-<missions>.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import asdict

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler import solve_request
from opportune.components.task.history import History
from opportune.components.task.lookahead import LookaheadRepair
from opportune.components.task.policy import Repair
from opportune.components.task.weighed import WeighedRepair
from opportune.components.user.core import Faults, UserLayer
from opportune.components.world.scenario import Submission

from .baselines import CancelLowest, GreedyRepair, NeverInterrupt, greedy_solve
from .hindsight import Bound, bound, done_names, share
from .mornings import GENERATORS
from .mornings_suspicious import suspicious
from .play import BENCH_OPTIONS, Measures, Solver, measure, play

POLICIES: dict[str, tuple[type[Repair], Solver]] = {
    "slides": (Repair, solve_request),
    "cancel-lowest": (CancelLowest, solve_request),
    "never-interrupt": (NeverInterrupt, solve_request),
    "greedy": (GreedyRepair, greedy_solve),
    "weighed": (WeighedRepair, solve_request),
    "lookahead": (LookaheadRepair, solve_request),  # its history: earlier mornings (history_of)
}
# The look-ahead's history: mornings of the same generator, seeds no mission plays.
HISTORY_SEEDS = range(1001, 1011)
# (measure, heading, format, scale)
SHOWN: tuple[tuple[str, str, str, float], ...] = (
    ("weighted_done", "weighted share done", "{:.3f}", 1.0),
    ("done", "tasks done", "{:.2f}", 1.0),
    ("weighted_end_min", "sum p e of done (min)", "{:.0f}", 1.0),
    ("cancelled", "cancelled", "{:.2f}", 1.0),
    ("interruptions", "interruptions", "{:.2f}", 1.0),
    ("lost_s", "op. time lost to interruptions (min)", "{:.2f}", 1 / 60),
    ("wasted_s", "done work thrown away (min)", "{:.2f}", 1 / 60),
    ("moved", "schedule moved per reschedule", "{:.3f}", 1.0),
    ("solves", "solves", "{:.1f}", 1.0),
    ("solve_cpu_s", "solve CPU (s)", "{:.3f}", 1.0),
)


class Results:
    """Every policy's runs of the same missions, what each run did that bought
    nothing, and each mission's hindsight bound (hindsight.py)."""

    def __init__(self, policies: list[str]) -> None:
        self.runs: dict[str, list[Measures]] = {name: [] for name in policies}
        self.suspicious: dict[str, list[int]] = {name: [] for name in policies}
        self.bounds: list[Bound] = []


def run_policies(
    missions: int,
    first_seed: int,
    policies: list[str],
    progress: Callable[[str], None] = print,
    generator: str = "uniform",
    hindsight: bool = True,
) -> Results:
    results = Results(policies)
    make = GENERATORS[generator]
    known = {name: POLICIES[name] for name in policies}
    if "lookahead" in known:
        history = history_of(generator, HISTORY_SEEDS)
        known["lookahead"] = (type("Lookahead", (LookaheadRepair,), {"history": history}), solve_request)
    t0 = time.process_time()
    for k in range(missions):
        scenario = make(first_seed + k)
        done: list[frozenset[str]] = []
        for name in policies:
            policy, solver = known[name]
            played = play(scenario, BENCH_OPTIONS, policy=policy, solver=solver)
            results.runs[name].append(measure(played))
            results.suspicious[name].append(len(suspicious(played)))
            done.append(done_names(played))
        if hindsight:
            achieved = [results.runs[name][-1].weighted_done for name in policies]
            results.bounds.append(bound(scenario, done_online=done, achieved=achieved))
        if (k + 1) % 10 == 0:
            progress(f"  {k + 1}/{missions} missions, {time.process_time() - t0:.0f} s CPU")
    return results


def history_of(generator: str, seeds: range) -> History:
    """The requests of earlier mornings (``seeds``), as a deployment's recordings hold them."""
    user = UserLayer(find_catalog(), find_map("office"))
    tasks = []
    for seed in seeds:
        for e in GENERATORS[generator](seed).events:
            if isinstance(e, Submission):
                _, made = user.new_task(e.request, e.at_s)
                if not isinstance(made, Faults):
                    tasks.append(made)
    return History.of(tasks, days=len(seeds))


def table(res: Results, missions: int, first_seed: int, generator: str = "uniform") -> str:
    results = res.runs
    names = list(results)
    head = "| measure (mean ± sd per mission) | " + " | ".join(names) + " |"
    lines = [head, "|---|" + "---|" * len(names)]
    if res.bounds:
        shares = {n: [share(m, b) for m, b in zip(results[n], res.bounds, strict=True)] for n in names}
        hind = statistics.mean(b.weighted_done for b in res.bounds)
        lines.append("| share of the hindsight bound (weighted share done over it) | " + " | ".join(
            f"{statistics.mean(shares[n]):.3f} (median {statistics.median(shares[n]):.3f})" for n in names) + " |")
        lines.append(f"| hindsight bound: weighted share done (mean) | {hind:.3f} |" + " |" * (len(names) - 1))
        ran = [b for b in res.bounds if b.share_done is not None]
        done, asked = sum(b.done for b in ran), sum(b.requests for b in ran)
        lines.append(f"| hindsight bound: share done (done / requests, where a hindsight run is the bound) | "
                     f"{done / max(1, asked):.3f} ({done}/{asked}) |" + " |" * (len(names) - 1))
        own = sum(b.done < 0 for b in res.bounds)
        searched = statistics.mean(b.searched for b in res.bounds)
        lines.append(f"| hindsight runs alone (mean); missions where a policy's own run is the bound | "
                     f"{searched:.3f}; {own} of {len(res.bounds)} |" + " |" * (len(names) - 1))
    for key, label, fmt, scale in SHOWN:
        cells = []
        for name in names:
            xs = [getattr(m, key) * scale for m in results[name]]
            sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
            cells.append(f"{fmt.format(statistics.mean(xs))} ± {fmt.format(sd)}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    per_solve = []
    for name in names:
        solves = sum(m.solves for m in results[name])
        per_solve.append(f"{1000 * sum(m.solve_cpu_s for m in results[name]) / max(1, solves):.1f}")
    lines.append("| solve CPU per solve (ms) | " + " | ".join(per_solve) + " |")
    totals = []
    for name in names:
        ms = results[name]
        totals.append(f"{sum(m.done for m in ms)} done, {sum(m.cancelled for m in ms)} cancelled, "
                      f"{sum(m.interruptions for m in ms)} interruptions")  # fmt: skip
    lines.append("| totals | " + " | ".join(totals) + " |")
    lines.append("| share done (done / requests, refused ones too) | " + " | ".join(
        f"{_share_done(results[n]):.3f} ({sum(m.done for m in results[n])}/"
        f"{sum(m.accepted + m.refused for m in results[n])})" for n in names) + " |")
    lines.append("| cancelled within 60 s of starting (all missions) | "
                 + " | ".join(str(sum(m.cancelled_soon for m in results[n])) for n in names) + " |")
    lines.append("| suspicious decisions (all missions) | "
                 + " | ".join(str(sum(res.suspicious[n])) for n in names) + " |")
    if "slides" in results:
        ref = results["slides"]
        cells = []
        for name in names:
            pairs = list(zip(results[name], ref, strict=True))
            better = sum(a.weighted_done > b.weighted_done + 1e-9 for a, b in pairs)
            worse = sum(a.weighted_done < b.weighted_done - 1e-9 for a, b in pairs)
            cells.append(f"{better} / {len(pairs) - better - worse} / {worse}")
        lines.append("| weighted share vs slides (better / same / worse missions) | " + " | ".join(cells) + " |")
    intro = (f"{missions} missions ({generator} mornings, seeds {first_seed}-{first_seed + missions - 1}), "
             "each under every policy; solver 2 s / 5 % gap (the hindsight bound 10 s / 1 %); "
             "CPU times are process CPU time")  # fmt: skip
    return intro + "\n\n" + "\n".join(lines)


def _share_done(ms: list[Measures]) -> float:
    """Tasks done over the requests (the refused ones too, not those their owners cancelled)."""
    return sum(m.done for m in ms) / max(1, sum(m.accepted + m.refused for m in ms))


def run(args: argparse.Namespace) -> int:
    asked = [p.strip() for p in args.policies.split(",") if p.strip()]
    policies = list(POLICIES) if asked == ["all"] else asked
    unknown = [p for p in policies if p not in POLICIES]
    if unknown:
        print(f"error: --policies: unknown policies: {', '.join(unknown)} (known: {', '.join(POLICIES)})", file=sys.stderr)
        return 2
    generator = getattr(args, "generator", "uniform")
    if generator not in GENERATORS:
        print(f"error: --generator: unknown generator: {generator} (known: {', '.join(GENERATORS)})", file=sys.stderr)
        return 2
    hindsight = not getattr(args, "no_hindsight", False)
    results = run_policies(args.missions, args.seed, policies, generator=generator, hindsight=hindsight)
    text = table(results, args.missions, args.seed, generator)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"policies-{generator}-{args.missions}"
    stem.with_suffix(".md").write_text(
        f"# opportune bench policies --missions {args.missions} --generator {generator}\n\n{text}\n")
    data = {name: [asdict(m) for m in ms] for name, ms in results.runs.items()}
    stem.with_suffix(".json").write_text(json.dumps(
        {"seed": args.seed, "generator": generator, "missions": data, "suspicious": results.suspicious,
         "hindsight": [asdict(b) for b in results.bounds]}, indent=0))  # fmt: skip
    print(f"wrote {stem}.md and {stem}.json")
    return 0
