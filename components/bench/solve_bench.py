"""``opportune bench solve``: the slides' experiments, every solver side by side.

Each pool is solved by each solver under each configuration, one thread
each, one after another (never two solves at once).  Every schedule a solver
returns is checked by the independent validator, and every claimed optimum
against what the other solvers found on the same pool: a mismatch fails
the run; so does a claimed optimum beaten under another configuration of
the same run.  Per size it reports how many pools each solver proved, its
median time to a proof (a pool it did not prove counts as never), and its
median gap to the best schedule any solver found for the pool in the run;
and, when several time limits ran, every pool where a longer limit ended
with a worse schedule than a shorter one.  Results go to ``bench/results/``
as JSON and markdown, with the command that made them, the clock the times
are on and the machine's load.

The clock (``--clock``): on ``wall`` every solver runs in this process and
its limit and times are wall seconds; on ``cpu`` Opportune's scheduler
(``opportune`` and ``paper``) runs in a worker process whose clock is that
process's CPU time (cpu_clock.py says how, and what it does not cover: HiGHS's
own limit), for an A/B on a shared machine; CP-SAT stays on the wall clock.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

from opportune.components.scheduler import plan
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.timing import earliest_times
from opportune.components.verify.validator import validate, validate_reply
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import ModelName, NoSolutionInTime, Scheduled, SolveOptions, entries_of

from . import cpsat, tsptw
from .cpu_clock import CpuClockScheduler
from .generate import GeneratedPool, PoolGenerator
from .routes import RouteGenerator
from .sets import CONFIGS, FAMILIES, FAMILIES_PER_SIZE, SLIDES, Case, cases

CLOCKS = ("wall", "cpu")
# The solvers that are Opportune's scheduler (``plan``): the ones ``--clock cpu`` moves to the CPU clock.
ON_CPU_CLOCK = ("opportune", "paper")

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
    known_objective: int | None = None  # the pool's known schedule (planted, a best tour), same units
    first_schedule_s: float | None = None  # when the reply says its first schedule was found
    clock: str = "wall"  # what time_s and first_schedule_s count: wall seconds, or the worker's CPU seconds
    wall_s: float | None = None  # the solve's wall seconds, whichever the clock


@dataclass(frozen=True)
class Item:
    """One pool of a run: its name, its size, and how to make it (on demand:
    a TSPTW instance of 200 customers is a map of 40 000 travel times)."""

    name: str
    size: int
    make: Callable[[], GeneratedPool]


def _tsptw_pool(inst: tsptw.Instance, priorities: str, mapping: str) -> GeneratedPool:
    return tsptw.convert(inst, priorities, mapping=mapping).pool


def groups(
    set_name: str,
    kinds: list[str],
    per_size: int | None,
    sizes: list[int] | None,
    priorities: str = "ones",
    mapping: str = "service",
) -> list[tuple[str, str, list[Item]]]:
    """(set, class, pools) of each table of a run."""
    if set_name == "families":
        out = []
        for part, kind, part_sizes in FAMILIES:
            chosen = [n for n in part_sizes if not sizes or n in sizes]
            if chosen:
                out.extend(groups(part, [kind], per_size or FAMILIES_PER_SIZE, chosen, priorities, mapping))
        return out
    if set_name == "tsptw":
        items = []
        taken: dict[int, int] = {}
        for inst in tsptw.instances(None if "all" in kinds else kinds, sizes):
            if per_size and taken.get(inst.customers, 0) >= per_size:
                continue
            taken[inst.customers] = taken.get(inst.customers, 0) + 1
            name = f"{inst.family}-{inst.name}" + ("" if priorities == "ones" else "-p0")
            items.append(Item(name, inst.customers, functools.partial(_tsptw_pool, inst, priorities, mapping)))
        label = "+".join(kinds) + ("" if priorities == "ones" else ", random priorities")
        return [(set_name, label + ("" if mapping == "service" else ", relaxed mapping"), items)]
    routes, gen = RouteGenerator(), PoolGenerator()

    def make(c: Case) -> GeneratedPool:
        if set_name == "routes":
            return routes.pool(c.size, c.seed, c.kind)  # type: ignore[arg-type]
        return gen.pool(c.size, c.seed, c.kind, feasible=c.feasible)  # type: ignore[arg-type]

    return [
        (
            set_name,
            kind,
            [Item(c.name, c.size, functools.partial(make, c)) for c in cases(set_name, kind, per_size, sizes)],
        )
        for kind in kinds
    ]


def known_objective(pool: GeneratedPool) -> int | None:
    """The objective of the pool's known schedule, in the default unit from now."""
    if not pool.known:
        return None
    unit = SolveOptions().time_unit_s
    return sum(e.priority * (e.end_s - pool.now_s) for e in pool.known) // unit


def solve_opportune(
    pool: GeneratedPool, limit: float, gap: float, model: ModelName, worker: CpuClockScheduler | None = None
) -> tuple[Run, list[str]]:
    """Opportune's scheduler on the pool: here on the wall clock, or in ``worker`` on its CPU clock."""
    options = SolveOptions(
        time_limit_s=limit, gap=gap, model=model, search_share=0.3 if model == "opportune" else 0
    )
    if worker is None:
        t0 = time.perf_counter()
        reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, options)
        elapsed = wall = time.perf_counter() - t0
    else:
        solved = worker.plan(pool.subtasks, pool.map, pool.state, pool.now_s, options)
        reply, elapsed, wall = solved.reply, solved.cpu_s, solved.wall_s
    violations = []
    entries = entries_of(reply)
    if entries:
        violations = [
            f"{v.code} {v.subtask_id}: {v.detail}"
            for v in validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply)
        ]
    q = statistics.mean((e.end_s - pool.now_s) / 60 for e in entries) if entries else None
    run = Run(
        pool.name,
        len(pool.subtasks),
        model,
        "",
        reply.solution_type,
        reply.objective if isinstance(reply, Scheduled) else None,
        reply.bound if isinstance(reply, Scheduled | NoSolutionInTime) else None,
        elapsed,
        q,
        reply.method,
        violations,
        first_schedule_s=getattr(reply, "first_schedule_s", None),
        clock="wall" if worker is None else "cpu",
        wall_s=wall,
    )
    return run, [e.subtask_id for e in entries]


def solve_with_cpsat(pool: GeneratedPool, limit: float, gap: float) -> tuple[Run, list[str]]:
    t0 = time.perf_counter()
    problem = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
    from opportune.components.scheduler.checks import precheck

    if precheck(problem):
        took = time.perf_counter() - t0
        return Run(
            pool.name, len(pool.subtasks), "cpsat", "", "check_failed", None, None, took, None, wall_s=took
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
        wall_s=elapsed,
    )
    return run, []


def cross_check(runs: list[Run], ignore_violations: bool = False) -> list[str]:
    """Claimed optima must agree with each other and beat every schedule found."""
    problems = []
    label = (
        (lambda r: f"{r.solver}@{r.config}") if len({r.config for r in runs}) > 1 else (lambda r: r.solver)
    )
    optimal = {label(r): r.objective for r in runs if r.solution_type == "optimal"}
    found = {label(r): r.objective for r in runs if r.objective is not None}
    infeasible = [label(r) for r in runs if r.solution_type == "infeasible"]
    if len(set(optimal.values())) > 1:
        problems.append(f"optima disagree: {optimal}")
    for solver, value in optimal.items():
        for other, obj in found.items():
            if obj is not None and value is not None and obj < value:
                problems.append(f"{solver} claims optimum {value} but {other} found {obj}")
    known = next((r.known_objective for r in runs if r.known_objective is not None), None)
    if infeasible and (found or known is not None):
        problems.append(f"{infeasible} claim infeasible but {sorted(found) or 'the pool'} has schedules")
    for solver, value in optimal.items():
        if known is not None and value is not None and known < value:
            problems.append(f"{solver} claims optimum {value} but the pool's known schedule has {known}")
    for r in [] if ignore_violations else runs:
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
    title: str,
    set_name: str,
    config: str,
    summaries: dict[str, dict],
    ratios: dict[str, float],
    clocks: dict[str, str] | None = None,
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
        clocks = clocks or {}
        on_cpu = clocks.get("opportune", "wall") == "cpu"
        lines.append(
            "Median over pools of Opportune's time / the other solver's time: "
            + ", ".join(f"{s} {r:.2f}" for s, r in ratios.items())
            + (
                " (Opportune's in CPU seconds; "
                + ", ".join(f"{s}'s in {'CPU' if clocks.get(s) == 'cpu' else 'wall'} seconds" for s in ratios)
                + ")"
                if on_cpu
                else ""
            )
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
    sizes: list[int] | None = None,
    priorities: str = "ones",
    mapping: str = "service",
    clock: str = "wall",
) -> int:
    if clock not in CLOCKS:
        raise ValueError(f"clock {clock!r}: choose from {', '.join(CLOCKS)}")
    if "cpsat" in solvers and not cpsat.available():
        progress("cpsat: OR-Tools is not installed (pip install '.[bench]'); left out")
        solvers = [s for s in solvers if s != "cpsat"]
    clocks = {s: clock if s in ON_CPU_CLOCK else "wall" for s in solvers}
    load_start = os.getloadavg()
    with _worker(clocks) as worker:
        out.mkdir(parents=True, exist_ok=True)
        report: list[str] = []
        records: list[dict] = []
        mismatches: list[str] = []
        every: dict[str, list[Run]] = {}  # pool -> its runs under every configuration
        for group_set, kind, todo in groups(set_name, kinds, per_size, sizes, priorities, mapping):
            for config in configs:
                limit, gap = CONFIGS[config]
                runs: dict[str, list[Run]] = {s: [] for s in solvers}
                t_start = time.perf_counter()
                for k, case in enumerate(todo, 1):
                    pool = case.make()
                    known = known_objective(pool)
                    per_pool: list[Run] = []
                    for solver in solvers:
                        if solver == "cpsat":
                            run, _ = solve_with_cpsat(pool, limit, gap)
                        else:
                            run, _ = solve_opportune(
                                pool,
                                limit,
                                gap,
                                "paper" if solver == "paper" else "opportune",
                                worker if clocks[solver] == "cpu" else None,
                            )
                        run.config = config
                        run.known_objective = known
                        runs[solver].append(run)
                        per_pool.append(run)
                        every.setdefault(case.name, []).append(run)
                        records.append({"set": group_set, "class": kind, **asdict(run)})
                    problems = cross_check(per_pool)
                    mismatches.extend(f"{case.name} [{config}]: {p}" for p in problems)
                    status = " ".join(
                        f"{r.solver}={r.solution_type}({r.time_s:.2f}{' CPU ' if r.clock == 'cpu' else ''}s)"
                        for r in per_pool
                    )
                    elapsed = time.perf_counter() - t_start
                    progress(
                        f"[set {group_set} {kind} {config}] {k}/{len(todo)} {case.name}: {status}  ({elapsed:.0f} s so far){'  MISMATCH' if problems else ''}"
                    )
                if not todo:
                    continue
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
                by_size = _by_size(runs, every)
                title = f"Set {group_set}, {kind} pools, {config} ({len(todo)} pools)"
                text = (
                    table(title, group_set, config, summaries, ratios, clocks)
                    + "\n"
                    + by_size
                    + _missed(runs)
                )
                print(text, flush=True)
                report.append(text)
        for name, pool_runs in every.items():
            if len({r.config for r in pool_runs}) > 1:
                mismatches.extend(
                    f"{name} [across configurations]: {p}"
                    for p in cross_check(pool_runs, ignore_violations=True)
                )
        worse = _worse_when_longer(every)
        report.append(worse)
        print(worse, flush=True)
        command = (
            " ".join(["opportune", "bench", "solve", *sys.argv[3:]])
            if sys.argv[1:3] == ["bench", "solve"]
            else ""
        )
        load = {"cores": os.cpu_count(), "start": list(load_start), "end": list(os.getloadavg())}
        header = (f"Made by `{command}`\n\n" if command else "") + _conditions(clocks, load) + "\n"
        stem = f"solve-{set_name}-{'+'.join(kinds)}-{'+'.join(configs)}".replace("%", "pct")
        if sizes:
            stem += "-n" + "+".join(map(str, sizes))
        if priorities != "ones":
            stem += f"-{priorities}"
        if mapping != "service":
            stem += f"-{mapping}"
        if clock != "wall":
            stem += f"-{clock}"
        result = {
            "clock": clock,
            "clocks": clocks,
            "load": load,
            "records": records,
            "mismatches": mismatches,
        }
        (out / f"{stem}.json").write_text(json.dumps(result, indent=1), encoding="utf-8")
        (out / f"{stem}.md").write_text(
            header + "\n".join(report) + _mismatch_text(mismatches), encoding="utf-8"
        )
        progress(f"wrote {out / (stem + '.json')} and {out / (stem + '.md')}")
        if mismatches:
            print(_mismatch_text(mismatches), file=sys.stderr)
            return 1
        return 0


@contextlib.contextmanager
def _worker(clocks: dict[str, str]) -> Iterator[CpuClockScheduler | None]:
    """The CPU-clock worker when a solver is on the CPU clock, else none."""
    if "cpu" not in clocks.values():
        yield None
        return
    with CpuClockScheduler() as worker:
        yield worker


def _conditions(clocks: dict[str, str], load: dict) -> str:
    """The report's lines on its clock and the machine's load."""
    on_cpu = [s for s, c in clocks.items() if c == "cpu"]
    on_wall = [s for s, c in clocks.items() if c == "wall"]
    if on_cpu:
        said = (
            f"Clock: cpu. {', '.join(on_cpu)} ran in a worker process whose clock is its own CPU time:"
            f" {'their' if len(on_cpu) > 1 else 'its'} time limits and every time reported for"
            f" {'them' if len(on_cpu) > 1 else 'it'} (solver time, time to proof, first"
            " schedule) are CPU seconds of that process (wall seconds in the JSON's wall_s); HiGHS inside"
            " the MIP still stops on its own wall clock, given what is left of the CPU budget"
            " (components/bench/cpu_clock.py)."
        )
        if on_wall:
            said += f" {', '.join(on_wall)}: wall clock (its own limit), beside it."
    else:
        said = "Clock: wall. Every time limit and every time reported is wall seconds."
    start, end = (", ".join(f"{x:.2f}" for x in load[k]) for k in ("start", "end"))
    return f"{said}\n\nMachine: {load['cores']} cores; load average (1, 5, 15 min) {start} at the start, {end} at the end.\n"


def _by_size(runs: dict[str, list[Run]], every: dict[str, list[Run]]) -> str:
    """Per size and solver: pools proven, the median time to a proof (a pool
    not proven counts as never: "-" when half or more were not), schedules
    found, and the median gap to the best schedule found for the pool by any
    solver under any configuration of this run."""
    sizes = sorted({r.size for rs in runs.values() for r in rs})
    solvers = list(runs)
    best = {
        name: min((r.objective for r in rs if r.objective is not None), default=None)
        for name, rs in every.items()
    }
    lines = [
        "| subtasks | "
        + " | ".join(f"{s}: proven / median s to proof / found / median gap to best" for s in solvers)
        + " |",
        "|---|" + "---|" * len(solvers),
    ]
    for n in sizes:
        cells = []
        for s in solvers:
            rs = [r for r in runs[s] if r.size == n]
            proven = sum(1 for r in rs if r.solution_type == "optimal")
            to_proof = statistics.median(
                r.time_s if r.solution_type == "optimal" else float("inf") for r in rs
            )
            gaps = [
                100 * (r.objective - b) / max(1, b)
                if r.objective is not None and b is not None
                else float("inf")
                for r in rs
                for b in [best.get(r.case)]
            ]
            gap = statistics.median(gaps)
            found = sum(1 for r in rs if r.objective is not None)
            cells.append(
                f"{proven}/{len(rs)} / {'-' if to_proof == float('inf') else f'{to_proof:.3f}'} / {found}/{len(rs)} / "
                + ("-" if gap == float("inf") else f"{gap:.2f} %")
            )
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _missed(runs: dict[str, list[Run]]) -> str:
    """Pools with a known schedule where a solver returned none (the worst
    answer a scheduler can give: it cancels tasks it could have done), and
    per size the median gap of the solver's schedule to the known one
    (negative: better than the planted route or the set's best tour)."""
    lines = []
    for solver, rs in runs.items():
        known = [r for r in rs if r.known_objective is not None]
        if not known:
            continue
        missed = [r.case for r in known if r.objective is None]
        gaps = []
        for n in sorted({r.size for r in known}):
            g = [100 * (r.objective - r.known_objective) / max(1, r.known_objective)
                 if r.objective is not None and r.known_objective is not None else float("inf")
                 for r in known if r.size == n]  # fmt: skip
            m = statistics.median(g)
            gaps.append(f"{n}: {'-' if m == float('inf') else f'{m:+.1f} %'}")
        firsts = []
        for n in sorted({r.size for r in rs}):
            told = [r.first_schedule_s for r in rs if r.size == n and r.first_schedule_s is not None]
            if told:
                firsts.append(f"{n}: {statistics.median(told):.2f} s (max {max(told):.2f})")
        lines.append(
            f"- {solver}: no schedule although one is known on {len(missed)}/{len(known)} pools"
            + (f" ({', '.join(missed)})" if missed else "")
            + "; median gap to the known schedule by size: "
            + ", ".join(gaps)
            + ("; first schedule found after, by size (of the pools with one): " + ", ".join(firsts) if firsts else "")
        )
    return ("\n" + "\n".join(lines) + "\n") if lines else ""


def _worse_when_longer(every: dict[str, list[Run]]) -> str:
    """Pools where a solver's schedule under a longer time limit (gap 0) is
    worse than under a shorter one: a longer limit should never end worse."""
    limits = {name: limit for name, (limit, gap) in CONFIGS.items() if gap == 0}
    found = []
    compared = 0
    for name, rs in every.items():
        for solver in {r.solver for r in rs}:
            mine = sorted(
                ((limits[r.config], r) for r in rs if r.solver == solver and r.config in limits),
                key=lambda x: x[0],
            )
            for (l1, a), (l2, b) in zip(mine, mine[1:], strict=False):
                if l2 > l1 and a.objective is not None:
                    compared += 1
                    if b.objective is None or b.objective > a.objective:
                        found.append(
                            f"- {name} {solver}: {a.objective} at {l1:g} s, {b.objective} at {l2:g} s"
                        )
    if not compared:
        return ""
    head = f"Longer time limit, worse schedule: {len(found)} of {compared} comparisons\n"
    return head + "\n".join(found) + "\n"


def _mismatch_text(mismatches: list[str]) -> str:
    if not mismatches:
        return "\nEvery schedule passed the validator; every claimed optimum agreed across solvers.\n"
    return "\nMISMATCHES:\n" + "\n".join(f"- {m}" for m in mismatches) + "\n"
