"""``opportune demo``: the simulated demo deployment run to the end, with a timeline.

It launches a deployment with a world playing a scenario (the built-in demo,
``deploy/demo.toml``), watches it from the launcher's session (:mod:`.run`),
prints the timeline and a summary, and plots the recording (the recorder's
Gantt chart) when matplotlib is there.  Exit codes: components/exits.py.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from opportune.components.errors import InputError
from opportune.components.exits import EXIT_FAILED
from opportune.components.launcher.arguments import positive_seconds
from opportune.components.launcher.commands import console, launch_options, peer_level
from opportune.components.launcher.failures import stopped
from opportune.components.runtime.clock import format_mission as hms
from opportune.components.runtime.datadir import data_dir, prune_old_journals
from opportune.components.runtime.signals import stop_on_signals
from opportune.schemas.common import Error


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    demo = sub.add_parser(
        "demo",
        help="run the simulated demo deployment to the end, with a timeline",
        epilog="examples:\n  opportune demo\n  opportune demo --scenario coffee_redo\n"
        "  opportune demo --logs --speed 240",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.add_argument("--deployment", default="demo", help="the deployment (default: the built-in demo)")
    demo.add_argument("--logs", action="store_true", help="also stream every peer's log")
    demo.add_argument(
        "--scenario",
        metavar="NAME",
        help="play this scenario (deploy/scenarios/NAME.toml, or a path) instead",
    )
    demo.add_argument(
        "--limit",
        type=positive_seconds,
        metavar="S",
        help="give up after S real seconds (default: twice the scenario's length at the speed, "
        "plus a minute, at least 180)",
    )
    demo.add_argument(
        "--recording",
        metavar="PATH",
        help="where the recording goes: a file (.mcap) or a folder (default: the deployment's, recordings/)",
    )
    launch_options(demo)
    demo.set_defaults(run=_demo)


def _demo(args: argparse.Namespace) -> int:
    from opportune.components.launcher.deployment import check_scenarios, find_deployment
    from opportune.components.launcher.discovery import announced, robot_from_env
    from opportune.components.launcher.launch import Launch, LaunchError
    from opportune.components.replay.commands import plot_after_demo
    from opportune.components.world.scenario import find_scenario

    from .run import limit_for, recording_to, run_demo, summary

    # a file with a [demo] table (a real robot's: deploy/ros2.toml) runs with it applied
    deployment = find_deployment(args.deployment, demo=True)
    worlds = [p for p in deployment.file.peers if p.kind == "world"]
    if not worlds:
        raise InputError(
            Error(
                code="no_world", detail="the demo needs a world peer with a scenario (in the file, or in its "
                "[demo] table)", where=deployment.source
            )
        )
    if args.scenario:  # the same deployment, its world playing another scenario
        import msgspec

        peers = [
            msgspec.structs.replace(p, config={**p.config, "scenario": args.scenario})
            if p.kind == "world"
            else p
            for p in deployment.file.peers
        ]
        deployment = msgspec.structs.replace(
            deployment, file=msgspec.structs.replace(deployment.file, peers=peers)
        )
        worlds = [p for p in peers if p.kind == "world"]
        check_scenarios(deployment, "--scenario")  # as the file's own scenario was when it was read
    scenario = find_scenario(str(worlds[0].config["scenario"]))
    if args.recording:
        deployment = recording_to(deployment, args.recording)
        # its folder made here (the recorder would): one that cannot be is said before anything starts
        folder = Path(args.recording) if not args.recording.endswith(".mcap") else Path(args.recording).parent
        folder.mkdir(parents=True, exist_ok=True)
    stop = stop_on_signals()
    wall0 = time.monotonic()
    data = data_dir()
    prune_old_journals(data / "journal")
    launch = Launch(
        deployment,
        speed=args.speed,
        port=args.port,
        robot=args.robot or robot_from_env(),
        echo=console(args) if args.logs else None,
        credentials=args.credentials,
        data=data,
        log_level=peer_level(args),
    )
    print(f"opportune demo: {deployment.file.description}")
    print(f"scenario {scenario.source}: {scenario.requests} requests, {len(scenario.events)} events")
    try:
        launch.start(stop)
    except LaunchError as exc:
        print(f"error: launch failed: {exc}", file=sys.stderr)
        launch.close()
        return EXIT_FAILED
    names = ", ".join(f"{p.name} ({p.ready_after_s:.2f} s)" for p in launch.peers)
    print(f"started {len(launch.peers)} peers, each its own process: {names}")
    print(f"mission clock x{launch.speed:g}; times below are mission times (h:mm:ss / m:ss)\n")
    limit = args.limit if args.limit is not None else limit_for(scenario, launch.speed)
    print(f"(gives up after {limit:.0f} s of wall time; --limit to change)")
    print(f"{'mission':>8}  {'what':<9} detail")
    with announced(launch):  # `opportune status` and `observe` find the demo while it runs
        watch, failure = run_demo(
            launch, scenario.requests, scenario.last_s, stop, limit_s=limit, out=launch.say
        )
        mission_end = launch.clock.now() if launch.clock else 0.0
        codes = launch.close()
    summary(watch)
    print(
        f"{watch.schedules} schedules; mission time {hms(mission_end)} in {time.monotonic() - wall0:.1f} s of wall time"
    )
    plot_after_demo(
        deployment, launch.robot, since=time.time() - (time.monotonic() - wall0), path=launch.recording
    )
    if failure:
        print(f"error: {failure}", file=sys.stderr)
    elif stop.is_set():
        print("interrupted", file=sys.stderr)
    return stopped(codes, failure or ("interrupted" if stop.is_set() else None))
