"""``opportune dashboard``: the web dashboard of a running deployment, until Ctrl-C."""

from __future__ import annotations

import argparse
import json
import sys

from opportune.components.launcher.arguments import positive_seconds, robot_name, zenoh_endpoint
from opportune.schemas import topics
from opportune.schemas.keys import every_robot


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    d = sub.add_parser(
        "dashboard",
        help="a web page and an HTTP API for a running robot or fleet (needs the 'dashboard' extra)",
        description="Serve a live web dashboard and an HTTP API for a running deployment (docs/dashboard.md).",
        epilog="examples:\n  opportune dashboard\n  opportune dashboard --deployment fleet\n"
        "  opportune dashboard --http 0.0.0.0:8470 --token \"$(openssl rand -hex 16)\"",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    d.add_argument("--deployment", metavar="NAME", help="which running deployment (office, fleet, or a file); default: the one running here")
    d.add_argument("--robot", type=robot_name, help="the namespace people address: a robot, or a fleet (default: the running deployment's)")
    d.add_argument("--connect", action="append", type=zenoh_endpoint, metavar="ENDPOINT", help="e.g. tcp/127.0.0.1:7460 (default: where the deployment running here listens)")
    d.add_argument("--speed", type=positive_seconds, help="the deployment's clock speed (default: its own, as its state file says, else the file's)")
    d.add_argument("--http", default="127.0.0.1:8470", metavar="HOST:PORT", help="where to serve (default 127.0.0.1:8470; port 0 a free one)")
    d.add_argument("--token", default="", help="every HTTP request must carry it (Bearer or ?token=); needed beyond loopback")
    d.add_argument("--day-start", default="", metavar="HH:MM", help="the building's time of day at mission time 0 (default: the deployment's)")
    d.add_argument("--zenoh", metavar="PROFILE", help="the Zenoh profile (default: the deployment's client_zenoh)")
    d.add_argument("--credentials", metavar="DIR", help="under a security profile: the folder with dashboard.pem")
    d.add_argument("--timeout", type=positive_seconds, default=10.0, metavar="S", help="how long to wait for the robot's state, without a state file")
    d.set_defaults(run=_dashboard)


def _dashboard(args: argparse.Namespace) -> int:
    try:
        from .layer import ROBOT_ROLES, Dashboard
    except ImportError as exc:
        print(
            f"dashboard: {exc.name or exc} is not installed; install the extra: pip install 'opportune[dashboard]'",
            file=sys.stderr,
        )
        return 2
    from opportune.components.launcher.attach import running_clock
    from opportune.components.launcher.deployment import find_deployment
    from opportune.components.launcher.discovery import resolve
    from opportune.layer import run_layer

    host, _, port = args.http.rpartition(":")
    if not port.isdigit():
        print(f"dashboard: --http {args.http!r} is not HOST:PORT", file=sys.stderr)
        return 2
    # the deployment, found as every client finds it (its state file: endpoint, profile, clock, day)
    target = resolve(deployment=args.deployment, robot=args.robot, connect=args.connect, profile=args.zenoh,
                     credentials=args.credentials)  # fmt: skip
    running = target.running
    d = find_deployment(running.source if running is not None else args.deployment or "office")
    robot = target.robot
    profile = target.profile or d.file.client_zenoh
    credentials = target.credentials or d.credentials(args.credentials)
    speed = args.speed or (running.speed if running is not None else d.file.speed)
    fleets = [p for p in d.file.peers if p.kind == "fleet"] if robot == d.robot else []
    robots = [str(r) for r in fleets[0].config.get("robots", [])] if fleets else []
    # a fleet: every robot's namespace on the robot roles (the fleet's own has no pool)
    keys = {role: every_robot(topic) for role, topic in ROBOT_ROLES.items()} if robots else {}
    if robots:
        keys["alive"] = every_robot(topics.ALIVE)
    told = None
    if running is not None and running.epoch and speed == running.speed:
        epoch, told = running.epoch, running.day
    else:  # no state file (another host's deployment): its launcher tells the clock (else the robot's state)
        epoch, told = running_clock(robot, target.connect, speed, args.timeout, profile, credentials, "dashboard",
                                    state_of=robots[0] if robots else robot)  # fmt: skip
    day = told or d.day(epoch, speed)
    config = {
        "robot": robot,
        "name": "dashboard",
        "zenoh": profile,
        "connect": target.connect,
        "credentials": credentials,
        "speed": speed,
        "epoch": epoch,
        "keys": keys,
        "robots": robots,
        "http_host": host.strip("[]") or "127.0.0.1",
        "http_port": int(port),
        "token": args.token,
        "day_start": args.day_start,
        # the building's day, as the deployment tells it: mission time 0 as an ISO 8601 time in its zone
        "timezone": day.timezone,
        "mission_start": day.at(0).isoformat(),
        "log_level": "WARNING",
        "wire_log": "off",  # a client of the deployment: its lines stay in its own console
    }
    for p in d.file.peers:  # the map and catalog the user layer checks requests against
        if p.kind in ("user", "fleet") and (p.robot is None or p.robot == robot):
            config["map"] = p.config.get("map", "office")
            if "catalog" in p.config:
                config["catalog"] = p.config["catalog"]
    return run_layer(["--config", json.dumps(config)], Dashboard, "dashboard")
