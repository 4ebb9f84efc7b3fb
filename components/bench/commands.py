"""``opportune bench ...``: every tool, registered with the main command.

Each ``opportune bench NAME`` is ``bench/NAME_bench.py`` (a tool of several
modules has a folder: ``chaos/``, ``fuzz/``).  This module holds only their
arguments: a bench's module is imported when it runs, so ``opportune --help``
(and every other command) loads no solver, no MCAP writer, no browser.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from opportune.components.runtime.datadir import results_dir

from .chaos.plan import KINDS
from .limits_bench import CASES
from .mornings_options import mornings_arguments
from .sets import CONFIGS, DEFAULT_CLASSES, GENERATED, ROUTE_CLASSES, SETS


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    bench = sub.add_parser(
        "bench", help="the tools: benchmarks, the chaos test, the fuzzers (components/bench/)"
    )
    which = bench.add_subparsers(title="benchmarks", metavar="BENCH")
    s = which.add_parser("solve", help="the slides' experiments: every solver side by side")
    s.add_argument(
        "--set",
        dest="set_name",
        choices=sorted([*SETS, "families"]),
        default="C",
        help="the slides' pool sets (A, B, C), large and wide (the first generator), routes (the second),"
        " tsptw (the public instances in bench/tsptw/), families (the last three in one run)",
    )
    s.add_argument(
        "--class",
        dest="kind",
        help="office, wide or both (the first generator's sets); day, chains or both (routes);"
        " dumas, gendreau, ohlmann, silva, comma-separated, or all (tsptw: a few instances per size of"
        " each); dumas-full, gendreau-full (every instance of those sets)",
    )
    s.add_argument(
        "--config",
        default="10s",
        help=f"one of {', '.join(CONFIGS)}, several comma-separated, or all".replace("%", "%%"),
    )
    s.add_argument("--sizes", help="comma-separated: only these pool sizes of the set")
    s.add_argument(
        "--solvers",
        help="comma-separated: opportune, paper, cpsat (default: all three; opportune,cpsat for routes, tsptw, families)",
    )
    s.add_argument(
        "--per-size", type=int, help="pools per size (default: the set's own count; tsptw: every instance)"
    )
    s.add_argument(
        "--priorities",
        choices=["ones", "random"],
        default="ones",
        help="tsptw: every priority 1 (total completion time) or drawn 1-10",
    )
    s.add_argument(
        "--mapping",
        choices=["service", "relaxed"],
        default="service",
        help="tsptw: ready times as windows on the service start (exact), or relaxed into earliest starts"
        " (for a scheduler without service windows; components/bench/tsptw.py)",
    )
    s.add_argument(
        "--clock",
        choices=["wall", "cpu"],
        default="wall",
        help="what Opportune's time limit and times count: wall seconds, or (cpu) the CPU seconds of a"
        " worker process it runs in, for an A/B on a shared machine; HiGHS inside the MIP and CP-SAT"
        " keep their wall-clock limits (bench/README.md)",
    )
    _results(s, _solve)
    r = which.add_parser("reschedule", help="one task added to a solved pool: time to the new optimum")
    r.add_argument("--size", type=int, default=15, help="tasks in each solved pool")
    r.add_argument("--pools", type=int, default=24, help="how many pools")
    r.add_argument(
        "--class",
        dest="kind",
        choices=["office", "wide", "both"],
        default="both",
        help="pools on the office map, with wide windows, or both",
    )
    _results(r, _reschedule)
    # opportune bench recorder: recorder_bench.py
    r = which.add_parser(
        "recorder", help="the recorder's sustained rate with no loss, beside a bare subscriber"
    )
    r.add_argument("--count", type=int, default=200_000, help="messages of the flat-out run")
    r.add_argument("--size", type=int, default=200, help="payload bytes")
    r.add_argument(
        "--rates",
        default="10000,20000,40000,60000,80000",
        help="paced rates (msg/s), comma-separated; empty: none",
    )
    r.add_argument("--keep", type=Path, help="keep the (last) recording at this path")
    r.set_defaults(run=_recorder)
    # opportune bench fuzz: fuzz_bench.py
    f = which.add_parser(
        "fuzz", help="send many broken inputs to a deployment's keys; count answers and crashes"
    )
    f.add_argument("--inputs", type=int, default=2000, help="how many broken inputs to send (default 2000)")
    f.add_argument("--seed", type=int, default=1, help="the random seed of the broken inputs")
    f.add_argument(
        "--deployment", default="office", help="the deployment to launch (default: the built-in office)"
    )
    f.add_argument(
        "--connect", metavar="ENDPOINT", help="fuzz a running deployment there instead of launching one"
    )
    f.add_argument(
        "--robot", help="the robot namespace (default: the deployment's, or fuzz-<pid> when launched)"
    )
    f.add_argument("--timeout", type=float, default=5.0, metavar="S", help="how long to wait for each answer")
    f.add_argument(
        "--files",
        action="store_true",
        help="broken files to the loaders instead (pool, deployment, map, recording, journal): files.py",
    )
    f.add_argument(
        "--kinds", default="", help="with --files: comma-separated kinds of file (default: all five)"
    )
    f.set_defaults(run=_fuzz)
    # opportune bench restart: restart_bench.py
    r = which.add_parser(
        "restart", help="kill a peer repeatedly: time to notice it and to have it running again"
    )
    r.add_argument(
        "--peer", default="scheduler", help="the peer to kill (default scheduler; recorder works too)"
    )
    r.add_argument("--rounds", type=int, default=5, help="kills (and restarts) to time")
    r.add_argument("--deployment", default="office", help="the deployment (default: the built-in office)")
    r.add_argument(
        "--signal",
        choices=["KILL", "STOP"],
        default="KILL",
        help="KILL (a crash) or STOP (a frozen peer: noticed only when its token's lease runs out)",
    )
    r.set_defaults(run=_restart)
    # opportune bench soak: soak_bench.py
    s = which.add_parser("soak", help="a fleet for days of random mornings at a high speed: memory, files, "
                                      "nothing lost (kills and a full disk on the way)")  # fmt: skip
    s.add_argument("--days", type=int, default=7, help="simulated days, a random morning each (default 7)")
    s.add_argument("--robots", type=int, default=3, help="robots of the fleet (default 3)")
    s.add_argument("--speed", type=float, default=1200.0, help="the mission clock's speed (default 1200: a day in 72 s)")
    s.add_argument("--seed", type=int, help="draws the mornings, the kills (default: a random one, printed)")
    s.add_argument("--kills-per-day", type=int, default=2, help="peers killed with SIGKILL each morning (default 2)")
    s.add_argument("--spare", default="", metavar="PEER,PEER",
                   help="peers never killed: user (the fleet layer), recorder, task (every robot's), r1/task ...")
    s.add_argument("--limit", type=float, default=3600.0, metavar="S", help="give up after S real seconds")
    s.add_argument("--sample-s", type=float, default=1.0, metavar="S", help="measure every S real seconds")
    s.add_argument("--tmpfs-mib", type=int, default=64, help="the data folder's tmpfs (default 64 MiB)")
    s.add_argument("--no-tmpfs", action="store_true", help="the data folder on the machine's disk (no full disk)")
    s.add_argument("--no-dashboard", action="store_true", help="no dashboard attached")
    _results(s, _soak, "the folder for the results (JSON, markdown, PNG)")
    # opportune bench chaos: chaos_bench.py
    c = which.add_parser(
        "chaos", help="kill each kind of peer at random moments of a busy mission; check no task is lost"
    )
    c.add_argument("--runs", type=int, default=3, help="missions, each with its own kills")
    c.add_argument(
        "--seed", type=int, help="draws the victims' order and the moments (default: a random one, printed)"
    )
    c.add_argument(
        "--kills",
        type=int,
        default=2,
        help="peers killed per run (default 2; raised so that the runs kill every kind at least once)",
    )
    c.add_argument(
        "--peers",
        default=",".join(KINDS),
        help=f"the peers to kill, in turn (default: all, {','.join(KINDS)})",
    )
    c.add_argument("--deployment", default="chaos", help="the deployment (default: the built-in chaos)")
    c.add_argument(
        "--out",
        type=Path,
        help="where the recordings and the task layer's journals go (default: the deployment's, "
        "recordings/ and journal/)",
    )
    c.add_argument(
        "--limit", type=float, default=120.0, metavar="S", help="give a run up after S real seconds"
    )
    c.add_argument(
        "--near-requests",
        action="store_true",
        help="kill just after a request is due (while it is answered), not anywhere in the mission",
    )
    c.add_argument("--logs", action="store_true", help="print each peer's last lines for every run")
    c.set_defaults(run=_chaos)
    # opportune bench burst: burst_bench.py
    b = which.add_parser(
        "burst", help="many requests at once: each answered, coalesced solves, reply latency"
    )
    b.add_argument("--requests", type=int, default=1000, help="requests in the burst")
    b.add_argument("--over-s", type=float, default=1.0, help="the burst's length in seconds (default 1)")
    b.add_argument("--deployment", default="office", help="the deployment (default: the built-in office)")
    b.add_argument("--seed", type=int, default=1, help="the random seed of the requests")
    b.add_argument("--limits", action="store_true", help="also time the scheduler against its time limit")
    b.add_argument("--client", help="every request from this one client (its Submit's client): with the "
                   "task layer's quota_per_client, the burst fills its quota, and one more request from "
                   "another client after it says whether the others are still served")
    _results(b, _burst, "where to write burst.json")
    # opportune bench limits: limits_bench.py
    b = which.add_parser(
        "limits", help="oversized solve requests: reply time against the limit, the next task's wait"
    )
    b.add_argument(
        "--cases", default=",".join(CASES), help=f"comma-separated, in order (default {','.join(CASES)})"
    )
    b.add_argument("--overrun", type=int, default=400, help="visits in the overrun case (default 400)")
    b.add_argument("--wait-s", type=float, default=60.0, help="how long to wait for each reply (default 60)")
    b.add_argument(
        "--deployment", default="office", help="the deployment to launch (default: the built-in office)"
    )
    b.add_argument("--connect", metavar="ENDPOINT", help="measure a running deployment there instead")
    b.add_argument("--robot", help="its robot namespace (with --connect)")
    b.add_argument("--out", type=Path, default=Path("bench/results"), help="where to write limits.json")
    b.set_defaults(run=_limits)
    # opportune bench monitor: monitor_bench.py
    m = which.add_parser(
        "monitor", help="the monitor core's rate, and event-to-command latency on real peers"
    )
    m.add_argument("--tasks", type=int, default=100, help="scheduled tasks the monitor core watches")
    m.add_argument("--updates", type=int, default=20_000, help="robot states fed to the monitor core")
    m.add_argument("--sizes", default="5,10,15", help="pool sizes (subtasks) for the real-peer latency")
    m.add_argument("--trials", type=int, default=60, help="events per pool size")
    m.add_argument("--speed", type=float, default=60.0, help="the mission clock's speed for the real peers")
    m.add_argument("--core-only", action="store_true", help="only (a), the monitor core")
    m.set_defaults(run=_monitor)
    # opportune bench fleet: fleet_bench.py
    f = which.add_parser(
        "fleet",
        help="robots and the fleet layer: assignments per second, cost vs random and greedy insertion",
    )
    f.add_argument("--robots", type=int, default=3, help="robots in the fleet (default 3)")
    f.add_argument(
        "--size", type=int, default=None, help="subtasks in the request stream (default 12 a robot)"
    )
    f.add_argument("--policies", default="cost,random,greedy", help="the fleet's policies to run, in order")
    f.add_argument(
        "--quote-gap",
        type=float,
        default=None,
        metavar="G",
        help="the quotes' MIP gap (the fleet's quote_gap; default: the fleet's own, 0; -1: the robots' own)",
    )
    f.add_argument("--idle", type=float, default=10.0, metavar="S", help="seconds of idle CPU measured")
    f.add_argument("--seed", type=int, default=1, help="the random seed of the request stream")
    f.add_argument(
        "--horizon", type=int, default=180, metavar="MIN", help="the stream's day, mission minutes"
    )
    f.add_argument("--speed", type=float, default=60.0, help="mission seconds per real second")
    f.add_argument(
        "--lead", type=int, default=30, metavar="MIN", help="a request arrives this long before its window"
    )
    f.add_argument("--in-flight", type=int, default=4, help="client threads of the burst")
    f.add_argument("--deployment", default="fleet", help="the fleet deployment to run")
    _results(f, _fleet, "the folder for the results")
    # opportune bench ros2: ros2_bench.py
    r2 = which.add_parser("ros2", help="the ROS 2 bridge (the ros2 extra): goal-to-first-pose latency, per-move "
                          "overhead against the built-in simulation, the bridge's memory")  # fmt: skip
    r2.add_argument("--moves", type=int, default=12, help="GoTo tasks sent in turn (default 12)")
    r2.add_argument("--speed", type=float, default=60.0, help="the mission clock's speed (default 60)")
    r2.add_argument(
        "--domain", type=int, default=77, help="the ROS_DOMAIN_ID, unless the environment sets one"
    )
    r2.add_argument("--timeout", type=float, default=120.0, metavar="S", help="wall seconds a task may take")
    _results(r2, _ros2)
    # opportune bench policies: policies_bench.py
    b = which.add_parser(
        "policies", help="repair policies side by side on seeded random missions (in process)"
    )
    b.add_argument("--missions", type=int, default=200, help="random missions each policy plays")
    b.add_argument("--seed", type=int, default=1, help="the first mission's seed")
    b.add_argument(
        "--policies",
        default="all",
        help="comma-separated names, or all: the slides' policy, its baselines, the weighed one and the look-ahead one (docs/policies.md)",
    )
    b.add_argument("--generator", default="uniform",
                   help="the mornings: uniform (mornings.py's morning) or rush (its rush_morning)")  # fmt: skip
    b.add_argument("--no-hindsight", action="store_true", help="skip each mission's hindsight bound")
    _results(b, _policies, "the folder for the results")
    # opportune bench dashboard: dashboard_bench.py
    d = which.add_parser(
        "dashboard",
        help="the dashboard in Chromium: submission to scheduled, the page's download, memory and CPU",
    )
    d.add_argument(
        "--submissions", type=int, default=20, help="tasks submitted through the form (default 20)"
    )
    d.add_argument(
        "--idle", type=float, default=20.0, metavar="S", help="fleet phase with nothing asked (default 20)"
    )
    d.add_argument(
        "--busy", type=float, default=40.0, metavar="S", help="fleet phase with submissions (default 40)"
    )
    d.add_argument(
        "--every", type=float, default=4.0, metavar="S", help="a submission every S seconds (default 4)"
    )
    _results(d, _dashboard, "the folder for the results")
    # opportune bench cli: cli_bench.py
    c = which.add_parser(
        "cli", help="submit, status and cancel from the command line: latency against 1 and N robots"
    )
    c.add_argument(
        "--robots", default="1,10", help="comma-separated: 1 the office robot, N a fleet of N (default 1,10)"
    )
    c.add_argument("--runs", type=int, default=10, help="runs of each command (default 10)")
    c.add_argument("--label", default="this", help="names the results: cli-LABEL.json and .md (default this)")
    c.add_argument(
        "--compare",
        metavar="REF",
        help="also time the git REF's command line (e.g. main): both installed from wheels, taking turns; "
        "results cli-before-after.json and .md",
    )
    _results(c, _cli, "the folder for the results")
    # opportune bench mornings: mornings_bench.py
    m = which.add_parser(
        "mornings", help="seeded random mornings in process, each run twice (issue 19's figures)"
    )
    mornings_arguments(m)
    m.set_defaults(run=_mornings)


# -- each bench's run: its module is imported only when it runs ------------------
def _results(
    bench: argparse.ArgumentParser,
    run: Callable[[argparse.Namespace], int],
    where: str = "the folder for the results (JSON, markdown)",
) -> None:
    """A bench's last two settings: ``--out``, where its results go, and what runs it."""
    bench.add_argument("--out", type=Path, default=results_dir(), help=where)
    bench.set_defaults(run=run)


def _recorder(args: argparse.Namespace) -> int:
    from .recorder_bench import run

    return run(args)


def _fuzz(args: argparse.Namespace) -> int:
    from .fuzz_bench import run

    return run(args)


def _restart(args: argparse.Namespace) -> int:
    from .restart_bench import run

    return run(args)


def _soak(args: argparse.Namespace) -> int:
    from .soak_bench import run

    return run(args)


def _chaos(args: argparse.Namespace) -> int:
    from .chaos_bench import run

    return run(args)


def _burst(args: argparse.Namespace) -> int:
    from .burst_bench import run

    return run(args)


def _limits(args: argparse.Namespace) -> int:
    from .limits_bench import run

    return run(args)


def _monitor(args: argparse.Namespace) -> int:
    from .monitor_bench import run

    return run(args)


def _ros2(args: argparse.Namespace) -> int:
    from .ros2_bench import run

    return run(args)


def _fleet(args: argparse.Namespace) -> int:
    from .fleet_bench import run

    return run(args)


def _policies(args: argparse.Namespace) -> int:
    from .policies_bench import run

    return run(args)


def _dashboard(args: argparse.Namespace) -> int:
    from .dashboard_bench import run

    return run(args)


def _cli(args: argparse.Namespace) -> int:
    from .cli_bench import run

    return run(args)


def _mornings(args: argparse.Namespace) -> int:
    from .mornings_bench import run

    return run(args)


def _solve(args: argparse.Namespace) -> int:
    from .solve_bench import run_bench

    kinds = _classes(args.set_name, args.kind)
    # "all": every configuration but 100 s, which is asked for by name (ten times the 10 s limit)
    every = [c for c in CONFIGS if c != "100s"]
    configs = every if args.config == "all" else [c.strip() for c in args.config.split(",")]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        raise SystemExit(
            f"opportune bench solve: unknown --config {unknown}; choose from {', '.join(CONFIGS)}"
        )
    new_sets = ("routes", "tsptw", "families")
    default = "opportune,cpsat" if args.set_name in new_sets else "opportune,paper,cpsat"
    solvers = [s.strip() for s in (args.solvers or default).split(",") if s.strip()]
    sizes = [int(x) for x in args.sizes.split(",")] if args.sizes else None
    if args.priorities != "ones" and args.set_name not in ("tsptw", "families"):
        raise SystemExit("opportune bench solve: --priorities is for --set tsptw (and families)")
    return run_bench(
        args.set_name,
        kinds,
        configs,
        solvers,
        args.out,
        args.per_size,
        sizes=sizes,
        priorities=args.priorities,
        mapping=args.mapping,
        clock=args.clock,
    )


def _classes(set_name: str, kind: str | None) -> list[str]:
    """The classes of ``--class`` for the set, or a clear exit naming the choices."""
    if set_name == "families":
        if kind:
            raise SystemExit("opportune bench solve: --set families runs its own classes; leave out --class")
        return ["all"]
    if set_name == "tsptw":
        from .tsptw import FAMILIES as TSPTW
        from .tsptw import FULL

        asked = [k.strip() for k in (kind or "all").split(",")]
        bad = [k for k in asked if k not in (*TSPTW, *FULL, "all")]
        if bad:
            raise SystemExit(
                f"opportune bench solve: --class {bad} is no TSPTW family; choose from "
                f"{', '.join((*TSPTW, *FULL))} or all (the kept few of the first four)"
            )
        return asked
    choices = ROUTE_CLASSES if set_name == "routes" else GENERATED
    if kind is None:
        return list(DEFAULT_CLASSES.get(set_name, ["office"]))
    if kind == "both":
        return list(choices)
    if kind not in choices:
        raise SystemExit(
            f"opportune bench solve: --set {set_name} has classes {', '.join(choices)} or both, not {kind!r}"
        )
    return [kind]


def _reschedule(args: argparse.Namespace) -> int:
    from .reschedule_bench import run_reschedule

    kinds = ["office", "wide"] if args.kind == "both" else [args.kind]
    return run_reschedule(args.size, args.pools, kinds, args.out)
