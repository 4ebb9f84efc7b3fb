"""The ``opportune`` command.

Exit codes (components/exits.py, docs/errors.md): 0 a schedule (or the
checks passed), 1 no schedule found, 2 bad input (the error says what and
where; nothing else happened); for the commands of a running deployment, 3
none could be reached and 4 it refused the request.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from opportune.components.errors import InputError, ListenError, Unreachable
from opportune.components.exits import (
    EXIT_FAILED,
    EXIT_INPUT,
    EXIT_INTERRUPTED,
    EXIT_NONE,
    EXIT_OK,
    EXIT_UNREACHABLE,
)
from opportune.components.runtime.datadir import DATA_ENV, data_dir

if TYPE_CHECKING:
    from opportune.components.domain.pool import Pool
    from opportune.schemas.common import Error
    from opportune.schemas.solve import SolveOptions, SolveReply

# The commands people script against a running deployment: their parser is built
# alone, from the one module that declares them, so they import nothing else
# (no other group's arguments, no pool loader, no solver's names): a robot's own
# software calls them, and their start-up is most of their answer's time
# (`opportune bench cli`, bench/README.md).
CLIENT_COMMANDS = frozenset({"submit", "cancel", "status"})
# the options that take a value on the command line before the command's name
_VALUED = frozenset({"--log-level", "--data-dir"})

def _label(reply: SolveReply) -> str:
    """What a solve reply's outcome is called (its type says it)."""
    from opportune.schemas.solve import (
        CheckFailed,
        GapReached,
        Infeasible,
        NoSolutionInTime,
        Optimal,
        SolverError,
        TimeLimitFeasible,
    )

    labels: dict[type, str] = {
        Optimal: "proven optimal",
        GapReached: "suboptimal (minimum gap reached)",
        TimeLimitFeasible: "suboptimal (time limit, with a solution)",
        Infeasible: "not found (proven infeasible)",
        NoSolutionInTime: "not found (time limit, no solution)",
        CheckFailed: "check failed",
        SolverError: "solver error",
    }
    return labels[type(reply)]


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv == ["--version"]:  # scripts ask it to check an install: no parser to build for it
        print(f"opportune {version()}")
        raise SystemExit(EXIT_OK)  # as argparse's version action ends
    _data_dir_first(argv)
    parser = _parser(only_clients=_command_of(argv) in CLIENT_COMMANDS and "_ARGCOMPLETE" not in os.environ)
    _complete(parser)
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        # a command of commands alone (`opportune bench`): its own help
        (getattr(args, "help_of", None) or parser).print_help()
        return EXIT_INPUT
    args.level = _level(args)
    logging.basicConfig(level=args.level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.run(args))
    except Unreachable as exc:
        _print_errors(exc.errors)
        return EXIT_UNREACHABLE
    except InputError as exc:
        _print_errors(exc.errors)
        return EXIT_INPUT
    except ListenError as exc:  # a port taken: the input may be right (as `up` and `router` say it)
        _print_errors(exc.errors)
        return EXIT_FAILED
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `opportune inspect --json | head`: the reader has had enough
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        # A place the command was told to write that cannot be (`schema --out /proc/x`, `plot -o`,
        # `certs DIR`, `demo --recording`): the file and why, not a traceback; the readers of files
        # say their own faults (InputError, above) before this, and so do the listeners that cannot
        # bind (errors.cannot_listen). One without a file name is said as it is, not as a file's.
        print(f"error: {exc.filename}: {exc.strerror or exc}" if exc.filename else f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT


def _command_of(argv: list[str]) -> str | None:
    """The command's name: the first word that is neither an option nor an option's value."""
    skip = False
    for arg in argv:
        if skip:
            skip = False
        elif arg in _VALUED:
            skip = True
        elif not arg.startswith("-"):
            return arg
    return None


def _data_dir_first(argv: list[str]) -> None:
    """``--data-dir DIR`` anywhere on the line sets $OPPORTUNE_DATA_DIR before the parser is
    built: the defaults it shows, and every peer and benchmark started, then agree."""
    for k, arg in enumerate(argv):
        value = None
        if arg == "--data-dir" and k + 1 < len(argv):
            value = argv[k + 1]
        elif arg.startswith("--data-dir="):
            value = arg.split("=", 1)[1]
        if value:
            os.environ[DATA_ENV] = str(Path(value).expanduser().resolve())


def _level(args: argparse.Namespace) -> int:
    """-v / -q / --log-level: the level of this command's log (and of ``up``'s console)."""
    if getattr(args, "log_level", None):
        return int(logging.getLevelName(args.log_level))
    step = getattr(args, "verbose", 0) - getattr(args, "quiet", 0)
    return max(logging.DEBUG, min(logging.ERROR, logging.INFO - 10 * step))


def _complete(parser: argparse.ArgumentParser) -> None:
    """Shell completion (argcomplete): active only when the shell asks for it."""
    if "_ARGCOMPLETE" not in os.environ:
        return
    try:
        import argcomplete
    except ImportError:
        return
    argcomplete.autocomplete(parser)


def common_options(p: argparse.ArgumentParser, top: bool = False) -> None:
    """The options every command takes.  On a subcommand their defaults are
    suppressed, so ``opportune -v status`` and ``opportune status -v`` agree."""
    default: dict[str, Any] = {} if top else {"default": argparse.SUPPRESS}
    p.add_argument(
        "-v",
        "--verbose",
        action="count",
        help="say more: DEBUG log lines (repeatable)",
        **({"default": 0} if top else default),
    )
    p.add_argument(
        "-q",
        "--quiet",
        action="count",
        help="say less: warnings and errors only (repeatable)",
        **({"default": 0} if top else default),
    )
    p.add_argument(
        "--log-level",
        choices=["DEBUG", "INFO", "WARNING", "ERROR"],
        help="the log level outright (default INFO; overrides -v/-q)",
        **default,
    )
    p.add_argument(
        "--data-dir",
        metavar="DIR",
        help=f"where recordings, journals, logs and bench results go (default: ${DATA_ENV}, else the "
        f"checkout you are in, else ~/.local/share/opportune; now {data_dir()})",
        **default,
    )


def _parser(only_clients: bool = False) -> argparse.ArgumentParser:
    """The whole command line; with ``only_clients``, the client commands alone (``submit``,
    ``cancel``, ``status``: the same parsers, built without the others)."""
    p = argparse.ArgumentParser(
        prog="opportune",
        description="Opportune: a task executive for mobile service robots.",
        epilog="exit codes: 0 success, 1 it did not work out (no schedule, a peer failed, the task was "
        "cancelled), 2 bad input, 3 no deployment reached, 4 the request was refused (docs/errors.md)",
    )
    p.add_argument("--version", action=_Version, nargs=0, help="show program's version number and exit")
    common_options(p, top=True)
    sub = p.add_subparsers(title="commands", metavar="COMMAND")
    if only_clients:
        from opportune.components.launcher.clients import register as register_clients

        register_clients(sub)
    else:
        _all_commands(sub)
    for command in _commands(p):
        common_options(command)
    return p


def _all_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    s = sub.add_parser(
        "solve",
        help="schedule the tasks of a pool file",
        epilog="examples:\n  opportune solve coffee\n  opportune solve deploy/pools/morning.toml --json\n"
        "  opportune solve my-pool.toml --time-limit 10 --gap 0.044 --model paper",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.add_argument("pool", help="a pool file (docs/pool-format.md) or a built-in name (opportune list pools)")
    s.add_argument(
        "--time-limit",
        type=float,
        metavar="S",
        help="solver time limit in seconds (default: the pool's, else 10)",
    )
    s.add_argument(
        "--gap",
        type=float,
        metavar="G",
        help="relative gap tolerance, e.g. 0.044 (default 0: prove optimality)",
    )
    s.add_argument("--model", choices=["opportune", "paper"], help="the MIP formulation (default opportune)")
    s.add_argument(
        "--time-unit", type=int, metavar="S", help="the scheduler's time step in seconds (default 60)"
    )
    s.add_argument("--json", action="store_true", help="print the solve reply as JSON")
    s.set_defaults(run=_solve)

    c = sub.add_parser("check", help="run the checks before solving, alone")
    c.add_argument("pool", help="a pool file or a built-in name (opportune list pools)")
    c.add_argument("--json", action="store_true", help="print the errors as JSON")
    c.set_defaults(run=_check)

    j = sub.add_parser(
        "schema", help="write the JSON Schema of every wire type, and the key table of the architecture doc"
    )
    j.add_argument(
        "--out", type=Path, default=Path("schemas/json"), help="folder to write to (default schemas/json)"
    )
    j.add_argument(
        "--docs",
        type=Path,
        default=Path("docs/architecture.md"),
        help="the doc whose key table is made from the topic table, if it exists (default docs/architecture.md)",
    )
    j.set_defaults(run=_schema)

    # Each group of commands registers itself (``register(subparsers)``), from a
    # module that imports only argparse's needs: what a command runs is imported
    # when it runs, so ``--version`` and ``--help`` load no solver, no MCAP, no web stack.
    for register in _groups():
        register(sub)


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Every option's help says its default (unless it says it already); examples
    in a command's epilog keep their lines."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        quiet: tuple[object, ...] = (None, False, [], argparse.SUPPRESS)
        if "default" not in text and action.option_strings and action.default not in quiet:
            text += " (default: %(default)s)"
        return text


def _commands(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """Every subcommand's parser, nested ones (``bench solve``) included."""
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):
                child.set_defaults(help_of=child)
                child.formatter_class = HelpFormatter
                found += [child, *_commands(child)]
    return found


def _groups() -> list[Callable[[argparse._SubParsersAction[argparse.ArgumentParser]], None]]:
    """Every group's ``register``, in the order of ``opportune --help``."""
    from opportune.components import listing
    from opportune.components.bench import commands as bench_commands
    from opportune.components.dashboard import commands as dashboard_commands
    from opportune.components.demo import commands as demo_commands
    from opportune.components.foxglove import commands as foxglove_commands
    from opportune.components.launcher import commands as launcher_commands
    from opportune.components.observer import commands as observer_commands
    from opportune.components.replay import commands as replay_commands
    from opportune.components.security import commands as security_commands

    return [
        launcher_commands.register,  # opportune up / router / attach / submit / cancel / status / logs
        demo_commands.register,  # opportune demo
        observer_commands.register,  # opportune observe
        replay_commands.register,  # opportune replay / inspect / plot
        dashboard_commands.register,  # opportune dashboard
        foxglove_commands.register,  # opportune foxglove
        security_commands.register,  # opportune certs
        listing.register,  # opportune list, opportune completion
        bench_commands.register,  # opportune bench ... (the tools: components/bench/)
    ]


class _Version(argparse.Action):
    """``--version``: the installed distribution's version, read only when asked (reading the
    package metadata costs a client command a fifth of its start-up)."""

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        print(f"opportune {version()}")  # on stdout, as argparse's own version action prints it
        parser.exit()


def version() -> str:
    import importlib.metadata

    try:
        return importlib.metadata.version("opportune")
    except importlib.metadata.PackageNotFoundError:
        from opportune.components import __version__

        return __version__




def _options(pool: Pool, args: argparse.Namespace) -> SolveOptions:
    import msgspec

    from opportune.schemas.common import Error
    from opportune.schemas.solve import SolveOptions

    option_of = {"time_limit_s": "--time-limit", "gap": "--gap", "model": "--model", "time_unit_s": "--time-unit"}
    changes = {"time_limit_s": args.time_limit, "gap": args.gap, "model": args.model, "time_unit_s": args.time_unit}
    changes = {k: v for k, v in changes.items() if v is not None}
    try:
        return msgspec.convert({**msgspec.to_builtins(pool.options), **changes}, SolveOptions)
    except msgspec.ValidationError as exc:
        from opportune.schemas.codec import validation_place

        detail, path = validation_place(exc)  # the pool's own options were checked when it was read
        where = option_of.get(path.removeprefix("$."), f"command line, {path}")
        raise InputError(Error(code="invalid_option", detail=detail, where=where)) from None


def _json_errors(args: argparse.Namespace, exc: InputError, shape: str) -> int:
    """With --json, bad input is answered on stdout too, in the shape the command
    prints (a solve reply, or check's ``{ok, errors}``), and on stderr for people."""
    import msgspec

    from opportune.schemas.solve import CheckFailed

    if shape == "solve":
        detail = "the pool file is not well formed"
        print(msgspec.json.encode(CheckFailed(detail=detail, errors=exc.errors)).decode())
    else:
        print(msgspec.json.encode({"ok": False, "errors": exc.errors}).decode())
    _print_errors(exc.errors)
    return EXIT_INPUT


def _plan_in_time(pool: Pool, options: SolveOptions) -> SolveReply:
    """The solve, answered within its time limit (and a grace): what cannot be
    set up in time is refused at once (``too_large``); a solve that overruns is
    stopped at its deadline with the best schedule it found (scheduler/worker.py)."""
    import time

    from opportune.components.scheduler.limits import OFFLINE, refusals, refused
    from opportune.components.scheduler.worker import context, solve_before
    from opportune.schemas.solve import SolveRequest

    request = SolveRequest(
        request_id="cli", map=pool.map, subtasks=pool.subtasks, state=pool.state, now_s=pool.now_s, options=options
    )
    errors = refusals(request, OFFLINE)
    if errors:
        return refused(request, errors)
    deadline = time.monotonic() + options.time_limit_s + OFFLINE.grace_s
    return solve_before(request, deadline, context("fork"), OFFLINE.max_memory_mb)  # no Zenoh here: fork is safe


def _solve(args: argparse.Namespace) -> int:
    import msgspec

    from opportune.components.domain.pool import load_pool
    from opportune.components.listing import pool_path as find_pool
    from opportune.schemas.solve import CheckFailed, Scheduled

    try:
        pool = load_pool(find_pool(args.pool))
        options = _options(pool, args)
    except InputError as exc:
        if not args.json:
            raise
        return _json_errors(args, exc, "solve")
    reply = _plan_in_time(pool, options)
    if args.json:
        print(msgspec.json.encode(reply).decode())
    else:
        _print_reply(pool, reply)
    if isinstance(reply, CheckFailed):
        if not args.json:
            _print_errors(reply.errors)
        return EXIT_INPUT
    return EXIT_OK if isinstance(reply, Scheduled) else EXIT_NONE


def _check(args: argparse.Namespace) -> int:
    import msgspec

    from opportune.components.domain.pool import load_pool
    from opportune.components.listing import pool_path as find_pool
    from opportune.components.runtime.clock import plural
    from opportune.components.scheduler.checks import precheck
    from opportune.components.scheduler.problem import build_problem

    try:
        pool = load_pool(find_pool(args.pool))
    except InputError as exc:
        if not args.json:
            raise
        return _json_errors(args, exc, "check")
    errors = precheck(build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, pool.options))
    if args.json:
        print(msgspec.json.encode({"ok": not errors, "errors": errors}).decode())
    elif errors:
        _print_errors(errors)
    else:
        print(
            f"ok: {plural(len(pool.subtasks), 'subtask')} of {plural(len(pool.tasks), 'task')} pass the checks"
        )
    return EXIT_INPUT if errors else EXIT_OK


def _schema(args: argparse.Namespace) -> int:
    import json

    from opportune.schemas.registry import TYPES, json_schema

    args.out.mkdir(parents=True, exist_ok=True)
    for name in TYPES:
        path = args.out / f"{name}.json"
        path.write_text(json.dumps(json_schema(name), indent=2, sort_keys=True) + "\n", encoding="utf-8")
    print(f"wrote {len(TYPES)} schemas to {args.out}")
    if args.docs.is_file():
        from opportune.schemas.topics import with_key_table

        text = args.docs.read_text(encoding="utf-8")
        args.docs.write_text(with_key_table(text), encoding="utf-8")
        print(f"wrote the key table of {args.docs}")
    return EXIT_OK


def _print_reply(pool: Pool, reply: SolveReply) -> None:
    from opportune.components.runtime.clock import format_mission, plural
    from opportune.schemas.solve import Scheduled, Suboptimal

    n_tasks = len({s.task_id for s in pool.subtasks})
    print(
        f"{pool.source}: {plural(n_tasks, 'task')}, {plural(len(pool.subtasks), 'subtask')}; "
        f"robot at {pool.state.location}, t={format_mission(pool.now_s)}"
    )
    if isinstance(reply, Scheduled) and reply.entries:
        rows = [("#", "subtask", "task", "start", "end", "location", "prio")]
        for k, e in enumerate(reply.entries, 1):
            where = (
                e.start_location
                if e.start_location == e.end_location
                else f"{e.start_location} -> {e.end_location}"
            )
            rows.append(
                (str(k), e.subtask_id, e.task_id, format_mission(e.start_s), format_mission(e.end_s), where, str(e.priority))
            )
        widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
        right = {0, 3, 4, 6}
        for r in rows:
            print(
                "  "
                + "  ".join(
                    v.rjust(w) if c in right else v.ljust(w)
                    for c, (v, w) in enumerate(zip(r, widths, strict=True))
                )
            )
    line = f"solution: {_label(reply)}"
    if isinstance(reply, Scheduled):
        line += f"; objective {reply.objective} (sum of priority x end, in units of {reply.time_unit_s} s)"
    if isinstance(reply, Suboptimal) and reply.gap is not None:
        line += f"; gap {100 * reply.gap:.2f} %"
    line += f"; solve {reply.solve_time_s:.3f} s, build {reply.build_time_s:.3f} s"
    print(line)
    if reply.detail:
        print(f"  {reply.detail}")


def _print_errors(errors: list[Error]) -> None:
    for e in errors:
        place = f"{e.where}: " if e.where else ""
        print(f"error: {place}{e.detail} [{e.code}]", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
