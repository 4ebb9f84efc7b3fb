"""``opportune bench solve``: the slides' experiments, every solver side by side.

Each pool is solved by each solver under each configuration, one thread
each, one after another (never two solves at once).  Every schedule a solver
returns is checked by the independent validator, and every claimed optimum
against what the other solvers found on the same pool: a mismatch fails
the run.  Results go to ``bench/results/`` as JSON and markdown.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from opportune.components.scheduler import plan
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.timing import earliest_times
from opportune.components.verify.validator import validate, validate_reply
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import SolveOptions

from . import cpsat
from .generate import GeneratedPool, PoolGenerator
from .sets import CONFIGS, SLIDES, cases

ROWS = [
    ("time_limit_no_solution", "Time out: no solut."),
    ("infeasible", "Proven infeasible"),
    ("check_failed", "Check failed"),
    ("optimal", "Proven optimal"),
    ("gap_reached", "Min. gap reached"),
    ("time_limit_feasible", "Time out: found"),
    ("found", "Solutions found"),
]


@dataclass
class Run:
    case: str
    size: int
    solver: str
    config: str
    solution_type: str
    objective: int | None
    bound: float | None
    time_s: float
    quality_min: float | None  # q = sum e_i / n, in minutes from now
    method: str = ""
    violations: list[str] = field(default_factory=list)


def solve_opportune(pool: GeneratedPool, limit: float, gap: float, model: str) -> tuple[Run, list[str]]:
    options = SolveOptions(
        time_limit_s=limit, gap=gap, model=model, search_share=0.3 if model == "opportune" else 0
    )  # type: ignore[arg-type]
    t0 = time.perf_counter()
    reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, options)
    elapsed = time.perf_counter() - t0
    violations = []
    if reply.entries:
        violations = [
            f"{v.code} {v.subtask_id}: {v.detail}"
            for v in validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply)
        ]
    q = statistics.mean((e.end_s - pool.now_s) / 60 for e in reply.entries) if reply.entries else None
    run = Run(
        pool.name,
        len(pool.subtasks),
        model,
        "",
        reply.solution_type,
        reply.objective,
        reply.bound,
        elapsed,
        q,
        reply.method,
        violations,
    )
    return run, [e.subtask_id for e in reply.entries]


def solve_with_cpsat(pool: GeneratedPool, limit: float, gap: float) -> tuple[Run, list[str]]:
    t0 = time.perf_counter()
    problem = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
    from opportune.components.scheduler.checks import precheck

    if precheck(problem):
        return Run(
            pool.name,
            len(pool.subtasks),
            "cpsat",
            "",
            "check_failed",
            None,
            None,
            time.perf_counter() - t0,
            None,
        ), []
    result = cpsat.solve_cpsat(problem, limit, gap)
    elapsed = time.perf_counter() - t0
    violations: list[str] = []
    q = None
    if result.order:
        times = earliest_times(problem, result.order)
        assert times is not None
        entries = [
            ScheduledSubtask(subtask_id=problem.subtasks[k].id, task_id=problem.subtasks[k].task_id, start_s=problem.to_seconds(s), end_s=problem.to_seconds(e),
                             start_location=problem.subtasks[k].start_location, end_location=problem.subtasks[k].end_location, priority=problem.priority[k])
            for k, s, e in zip(result.order, *times, strict=True)
        ]  # fmt: skip
        violations = [
            f"{v.code} {v.subtask_id}: {v.detail}"
            for v in validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries)
        ]
        q = statistics.mean((e.end_s - pool.now_s) / 60 for e in entries)
    run = Run(
        pool.name,
        len(pool.subtasks),
        "cpsat",
        "",
        result.solution_type,
        result.objective,
        result.bound,
        elapsed,
        q,
        "cpsat",
        violations,
    )
    return run, []


def cross_check(runs: list[Run]) -> list[str]:
    """Claimed optima must agree with each other and beat every schedule found."""
    problems = []
    optimal = {r.solver: r.objective for r in runs if r.solution_type == "optimal"}
    found = {r.solver: r.objective for r in runs if r.objective is not None}
    infeasible = [r.solver for r in runs if r.solution_type == "infeasible"]
    if len(set(optimal.values())) > 1:
        problems.append(f"optima disagree: {optimal}")
    for solver, value in optimal.items():
        for other, obj in found.items():
            if obj is not None and value is not None and obj < value:
                problems.append(f"{solver} claims optimum {value} but {other} found {obj}")
    if infeasible and found:
        problems.append(f"{infeasible} claim infeasible but {sorted(found)} found schedules")
    for r in runs:
        if r.violations:
            problems.append(f"{r.solver}: the validator rejects its schedule: {r.violations[:3]}")
    return problems


def summarize(runs: list[Run]) -> dict[str, object]:
    n = len(runs)
    share = {key: sum(1 for r in runs if r.solution_type == key) / n for key, _ in ROWS if key != "found"}
    share["found"] = sum(1 for r in runs if r.objective is not None) / n
    times = [r.time_s for r in runs]
    proven = [r.time_s for r in runs if r.solution_type == "optimal"]
    quality = [r.quality_min for r in runs if r.quality_min is not None]
    return {
        "pools": n,
        "share": share,
        "time_mean_s": statistics.mean(times),
        "time_sd_s": statistics.pstdev(times),
        "time_median_s": statistics.median(times),
        "time_max_s": max(times),
        "median_time_to_proven_s": statistics.median(proven) if proven else None,
        "quality_mean_min": statistics.mean(quality) if quality else None,
        "quality_sd_min": statistics.pstdev(quality) if quality else None,
    }


def table(
    title: str, set_name: str, config: str, summaries: dict[str, dict], ratios: dict[str, float]
) -> str:
    solvers = list(summaries)
    slides = SLIDES.get((set_name, config), {})
    head = ["", f"slides ({config})", *solvers]
    lines = [f"### {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, label in ROWS:
        cells = [f"{100 * summaries[s]['share'][key]:.1f}%" for s in solvers]
        lines.append(f"| {label} | {slides.get(key, '')} | " + " | ".join(cells) + " |")
    lines.append(
        f"| Av. solver time (s) | {slides.get('time', '')} | "
        + " | ".join(f"{summaries[s]['time_mean_s']:.3f} ± {summaries[s]['time_sd_s']:.3f}" for s in solvers)
        + " |"
    )
    lines.append(
        "| Median time (s) | | " + " | ".join(f"{summaries[s]['time_median_s']:.3f}" for s in solvers) + " |"
    )
    lines.append(
        "| Median time to a proven optimum (s) | | "
        + " | ".join(_fmt(summaries[s]["median_time_to_proven_s"], ".3f") for s in solvers)
        + " |"
    )
    lines.append(
        f"| Av. quality (min) | {slides.get('quality', '')} | "
        + " | ".join(_quality(summaries[s]) for s in solvers)
        + " |"
    )
    if ratios:
        lines.append("")
        lines.append(
            "Median over pools of Opportune's time / the other solver's time: "
            + ", ".join(f"{s} {r:.2f}" for s, r in ratios.items())
        )
    return "\n".join(lines) + "\n"


def _fmt(x: object, spec: str) -> str:
    return "" if x is None else format(x, spec)


def _quality(s: dict) -> str:
    return "" if s["quality_mean_min"] is None else f"{s['quality_mean_min']:.0f} ± {s['quality_sd_min']:.0f}"


def run_bench(
    set_name: str,
    kinds: list[str],
    configs: list[str],
    solvers: list[str],
    out: Path,
    per_size: int | None = None,
    progress: Callable[[str], None] = lambda line: print(line, file=sys.stderr, flush=True),
) -> int:
    gen = PoolGenerator()
    if "cpsat" in solvers and not cpsat.available():
        progress("cpsat: OR-Tools is not installed (pip install '.[bench]'); left out")
        solvers = [s for s in solvers if s != "cpsat"]
    out.mkdir(parents=True, exist_ok=True)
    report: list[str] = []
    records: list[dict] = []
    mismatches: list[str] = []
    for kind in kinds:
        todo = cases(set_name, kind, per_size)
        for config in configs:
            limit, gap = CONFIGS[config]
            runs: dict[str, list[Run]] = {s: [] for s in solvers}
            t_start = time.perf_counter()
            for k, case in enumerate(todo, 1):
                pool = gen.pool(case.size, case.seed, case.kind, feasible=case.feasible)  # type: ignore[arg-type]
                per_pool: list[Run] = []
                for solver in solvers:
                    if solver == "cpsat":
                        run, _ = solve_with_cpsat(pool, limit, gap)
                    else:
                        run, _ = solve_opportune(pool, limit, gap, solver)
                    run.config = config
                    runs[solver].append(run)
                    per_pool.append(run)
                    records.append({"set": set_name, "class": kind, **asdict(run)})
                problems = cross_check(per_pool)
                mismatches.extend(f"{case.name} [{config}]: {p}" for p in problems)
                status = " ".join(f"{r.solver}={r.solution_type}({r.time_s:.2f}s)" for r in per_pool)
                elapsed = time.perf_counter() - t_start
                progress(
                    f"[set {set_name} {kind} {config}] {k}/{len(todo)} {case.name}: {status}  ({elapsed:.0f} s so far){'  MISMATCH' if problems else ''}"
                )
            summaries = {s: summarize(rs) for s, rs in runs.items()}
            ratios = {}
            if "opportune" in runs:
                for other in solvers:
                    if other != "opportune":
                        per = [
                            a.time_s / max(b.time_s, 1e-6)
                            for a, b in zip(runs["opportune"], runs[other], strict=True)
                        ]
                        ratios[other] = statistics.median(per)
            by_size = _by_size(runs)
            title = f"Set {set_name}, {kind} pools, {config} ({len(todo)} pools)"
            text = table(title, set_name, config, summaries, ratios) + "\n" + by_size
            print(text, flush=True)
            report.append(text)
    stem = f"solve-{set_name}-{'+'.join(kinds)}-{'+'.join(configs)}".replace("%", "pct")
    (out / f"{stem}.json").write_text(
        json.dumps({"records": records, "mismatches": mismatches}, indent=1), encoding="utf-8"
    )
    (out / f"{stem}.md").write_text("\n".join(report) + _mismatch_text(mismatches), encoding="utf-8")
    progress(f"wrote {out / (stem + '.json')} and {out / (stem + '.md')}")
    if mismatches:
        print(_mismatch_text(mismatches), file=sys.stderr)
        return 1
    return 0


def _by_size(runs: dict[str, list[Run]]) -> str:
    sizes = sorted({r.size for rs in runs.values() for r in rs})
    solvers = list(runs)
    lines = [
        "| subtasks | " + " | ".join(f"{s}: proven / median s" for s in solvers) + " |",
        "|---|" + "---|" * len(solvers),
    ]
    for n in sizes:
        cells = []
        for s in solvers:
            rs = [r for r in runs[s] if r.size == n]
            proven = sum(1 for r in rs if r.solution_type == "optimal")
            cells.append(f"{proven}/{len(rs)} / {statistics.median(r.time_s for r in rs):.3f}")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _mismatch_text(mismatches: list[str]) -> str:
    if not mismatches:
        return "\nEvery schedule passed the validator; every claimed optimum agreed across solvers.\n"
    return "\nMISMATCHES:\n" + "\n".join(f"- {m}" for m in mismatches) + "\n"
