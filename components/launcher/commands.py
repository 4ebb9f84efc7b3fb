"""The CLI subcommands of running deployments: up, demo, router (and, from
:mod:`.clients` and :mod:`.logs`, submit, cancel, status, logs).

``up`` and ``demo`` write into the data folder (runtime/datadir.py): the
recording, the journal, one log file per peer; and leave a state file in the
runtime folder while they run, so that clients find them (discovery.py).
Exit codes: components/exits.py (0 a clean stop, 1 a peer failed or the
demo did not finish, 2 bad input).
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
from typing import Any

from opportune.components.errors import InputError
from opportune.components.exits import EXIT_FAILED
from opportune.components.runtime.datadir import data_dir, prune_old_journals
from opportune.components.runtime.signals import stop_on_signals
from opportune.schemas.common import Error

from .arguments import port_number, positive_seconds, robot_name, zenoh_endpoint
from .discovery import announced, robot_from_env


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    up = sub.add_parser(
        "up",
        help="launch every peer of a deployment file, until Ctrl-C",
        epilog="examples:\n  opportune up office\n  opportune up office --robot r7 --port 7460 -q\n"
        "  opportune up my-building.toml --speed 1",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    up.add_argument("deployment", help="a deployment file (deploy/*.toml) or a built-in name (demo, office)")
    launch_options(up)
    up.add_argument("--host", help="start only this host's peers (a [hosts.NAME] table; docs/multihost.md)")
    up.add_argument(
        "--connect",
        action="append",
        type=zenoh_endpoint,
        metavar="ENDPOINT",
        help="with --host: the router to connect to, instead of the file's (repeat)",
    )
    up.add_argument(
        "--epoch",
        type=float,
        metavar="WALL",
        help="the mission clock's epoch (seconds since 1970) instead of the clock owner's",
    )
    up.set_defaults(run=_up)

    r = sub.add_parser("router", help="run the Zenoh router that a deployment's hosts connect to")
    r.add_argument("--listen", action="append", default=[], type=zenoh_endpoint, metavar="ENDPOINT", help="e.g. tcp/10.0.0.1:7447")
    r.add_argument("--zenoh", default="router", help="its profile (default deploy/zenoh/router.json5)")
    r.set_defaults(run=_router)


    from .attach import register as register_attach  # attach
    from .clients import register as register_clients  # submit, cancel, status
    from .logs import register as register_logs  # logs

    register_clients(sub)
    register_logs(sub)
    register_attach(sub)


def launch_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--speed", type=positive_seconds, help="mission seconds per real second (default: the file's)"
    )
    p.add_argument(
        "--port", type=port_number, help="the launcher's loopback port (default: the file's; 0 a free one)"
    )
    p.add_argument("--robot", type=robot_name, help="the robot namespace (default: the file's)")
    p.add_argument(
        "--credentials",
        metavar="DIR",
        help="a security profile's folder (opportune certs; default: the file's)",
    )


# -- up ----------------------------------------------------------------------
def _up(args: argparse.Namespace) -> int:
    from .deployment import find_deployment
    from .discovery import already_running
    from .failures import stopped
    from .launch import Launch, LaunchError

    deployment = find_deployment(args.deployment)
    robot = args.robot or robot_from_env() or deployment.robot
    if args.host is None and (other := already_running(deployment.name, robot)) is not None:
        raise InputError(
            Error(
                code="already_running",
                detail=f"{other.label} is already up; stop it first, or start this one with --robot NAME",
                where=args.deployment,
            )
        )
    data = data_dir()
    prune_old_journals(data / "journal")
    stop = stop_on_signals()
    launch = Launch(
        deployment,
        speed=args.speed,
        port=args.port,
        robot=robot,
        echo=console(args),
        credentials=args.credentials,
        host=args.host,
        connect=args.connect,
        epoch=args.epoch,
        data=data,
        log_level=peer_level(args),
    )
    try:
        launch.start(stop)
    except LaunchError as exc:
        print(f"error: launch failed: {exc}", file=sys.stderr)
        launch.close()
        return EXIT_FAILED
    # the launcher's own lines go through its lock, never inside a peer's log line
    for p in launch.peers:
        launch.say(f"started {p.name} ({p.spec.kind}, pid {p.process.pid}), ready in {p.ready_after_s:.2f} s")
    on = (
        f" (host {launch.host}, connected to {', '.join(launch.connect) or 'nothing'})" if launch.host else ""
    )
    if launch.host and not launch.owns_clock and args.epoch is None:
        launch.say(
            f"mission clock from host {deployment.clock_host}, "
            f"whose wall clock is {1000 * launch.clock_offset_s:+.1f} ms from ours "
            f"(within {500 * launch.clock_round_trip_s:.1f} ms)"
        )
    with announced(launch) as state:
        assert launch.day is not None
        launch.say(f"times of day: {launch.day.describe()}")
        launch.say(
            f"logs: {launch.logs}/<peer>.log (opportune logs PEER); recording: {launch.recording or '-'}"
        )
        launch.say(
            f"deployment {deployment.source}{on} up: robot {launch.robot} at {launch.endpoint}, "
            f"clock x{launch.speed:g}; clients on this machine find it ({state}); Ctrl-C stops it"
        )
        failure = launch.wait(stop)
        if failure:
            launch.say(f"error: {failure}", err=True)
        codes = launch.close()
    return stopped(codes, failure)


LINE_LEVEL = re.compile(r"^\S+ (DEBUG|INFO|WARNING|ERROR|CRITICAL) ")


def console(args: argparse.Namespace) -> Any:
    """How ``up`` shows its peers' log lines: those at the console's level or above
    (every line also goes to the peer's log file), flushed line by line so that a
    pipe (``| tee``) does not hold them back."""
    level = getattr(args, "level", logging.INFO)

    def echo(line: str) -> None:
        _, _, text = line.partition(" | ")
        m = LINE_LEVEL.match(text)
        if m and logging.getLevelNamesMapping()[m.group(1)] < level:
            return
        print(line, flush=True)

    return echo


def peer_level(args: argparse.Namespace) -> str:
    """The peers' own level: INFO at least, so their log files say what happened; DEBUG with -v."""
    return "DEBUG" if getattr(args, "level", logging.INFO) <= logging.DEBUG else "INFO"


def _router(args: argparse.Namespace) -> int:
    from .router import run_router

    return run_router(args.zenoh, args.listen, stop_on_signals(), out=lambda line: print(line, flush=True))
