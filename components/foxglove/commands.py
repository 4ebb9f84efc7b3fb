"""``opportune foxglove``: stream a running deployment to Foxglove, live."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from opportune.components.launcher.arguments import host_port, robot_name, zenoh_endpoint


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from opportune.components.replay.commands import recording_path

    f = sub.add_parser(
        "foxglove",
        help="stream a running deployment to Foxglove over its WebSocket protocol (read-only)",
        epilog="examples:\n  opportune foxglove\n  opportune foxglove --deployment fleet\n"
        "  opportune foxglove --check demo      # the newest recording of the demo, against the shipped layout",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    f.add_argument("--deployment", metavar="NAME", help="which running deployment (office, fleet, or a file); default: the one running here")
    f.add_argument("--robot", type=robot_name, help="the robot namespace (default: the running deployment's)")
    f.add_argument("--connect", action="append", type=zenoh_endpoint, metavar="ENDPOINT", help="e.g. tcp/127.0.0.1:7460 (default: where the deployment running here listens)")
    f.add_argument("--listen", type=host_port, default="127.0.0.1:8765", metavar="HOST:PORT", help="Foxglove connects here (default 127.0.0.1:8765; port 0 a free one)")
    f.add_argument("--map", default="office", help="the building the 3D scene draws (default office)")
    f.add_argument("--zenoh", help="the Zenoh profile (default: the deployment's client_zenoh)")
    f.add_argument("--credentials", metavar="DIR", help="under a security profile: your credentials")
    f.add_argument("--identity", default="recorder", help="your name in --credentials (default recorder: reads everything)")
    f.add_argument("--check", metavar="RECORDING", type=recording_path,
                   help="instead: check that every panel of --layout finds what it reads in RECORDING (an .mcap, or a "
                   "deployment's name for its newest recording: demo)")
    f.add_argument("--layout", type=Path, help="the Foxglove layout (default: the shipped deploy/foxglove/opportune.json)")
    f.add_argument("--write-layout", metavar="FILE", type=Path,
                   help="instead: write the layout for --robot (the shipped one names the robot 'demo') to FILE, "
                   "for Foxglove's Import from file")
    f.set_defaults(run=_foxglove)


def _write_layout(out: Path, robot: str | None, layout_file: Path | None) -> int:
    from opportune.components.domain.files import builtin

    from .layout import LAYOUT_ROBOT, for_robot

    if not robot:
        print("foxglove: --write-layout needs --robot (the robot namespace the layout is for)", file=sys.stderr)
        return 2
    path = layout_file or builtin("foxglove/opportune.json")
    try:
        layout = json.loads(path.read_text(encoding="utf-8"))
        out.write_text(json.dumps(for_robot(layout, robot), indent=2) + "\n", encoding="utf-8")
    except (OSError, json.JSONDecodeError) as exc:
        print(f"foxglove: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}: the layout of {path.name} for robot {robot} (its topics under opportune/{robot}/"
          f"{'' if robot != LAYOUT_ROBOT else ', as shipped'})")  # fmt: skip
    return 0


def _check(recording: Path, layout_file: Path | None) -> int:
    """Which panel shows what of the recording; exit 1 if a panel would miss what it reads."""
    from opportune.components.domain.files import builtin
    from opportune.components.errors import InputError
    from opportune.components.replay.reading import read_recording

    from .layout import LAYOUT_ROBOT, for_robot, problems, recording_robot, shows

    path = layout_file or builtin("foxglove/opportune.json")
    try:
        layout = json.loads(path.read_text(encoding="utf-8"))
        rec = read_recording(recording)
    except (OSError, json.JSONDecodeError) as exc:
        print(f"foxglove: cannot read the layout {path}: {exc}", file=sys.stderr)
        return 2
    except InputError as exc:
        print(f"foxglove: {exc}", file=sys.stderr)
        return 2
    robot = recording_robot(rec)
    if layout_file is None and robot is not None and robot != LAYOUT_ROBOT:
        layout = for_robot(layout, robot)  # the shipped layout, for the recording's robot
        print(f"(the shipped layout for robot {robot}: opportune foxglove --write-layout FILE --robot {robot} writes it)")
    print(f"layout {path} on {recording}:")
    for line in shows(layout, rec):
        print(f"  {line}")
    wrong = problems(layout, rec)
    for line in wrong:
        print(f"missing: {line}", file=sys.stderr)
    print("every panel finds what it reads" if not wrong else f"{len(wrong)} problems")
    return 1 if wrong else 0


def _foxglove(args: argparse.Namespace) -> int:
    if args.write_layout is not None:
        return _write_layout(args.write_layout, args.robot, args.layout)
    if args.check is not None:
        return _check(args.check, args.layout)
    try:
        import foxglove  # noqa: F401
    except ImportError:
        print("foxglove: foxglove-sdk is not installed; pip install 'opportune[dashboard]'", file=sys.stderr)
        return 2
    from opportune.components.launcher.deployment import find_deployment
    from opportune.components.launcher.discovery import resolve
    from opportune.components.runtime.signals import stop_on_signals

    from .live import FLEET_ALIVE, FLEET_KEYS, stream

    # the deployment, found as every client finds it (its state file)
    target = resolve(deployment=args.deployment, robot=args.robot, connect=args.connect, profile=args.zenoh,
                     credentials=args.credentials)  # fmt: skip
    d = find_deployment(target.running.source if target.running is not None else args.deployment or "office")
    robot, connect = target.robot, target.connect
    host, _, port = args.listen.rpartition(":")
    host = host.strip("[]") or "127.0.0.1"  # [::1]:8765 listens on ::1, as dashboard --http
    fleet = robot == d.robot and any(p.kind == "fleet" for p in d.file.peers)
    keys = FLEET_KEYS if fleet else []  # a fleet: every robot's namespace
    alive = FLEET_ALIVE if fleet else []
    return stream(
        robot, connect, stop_on_signals(), port=int(port), host=host, map_name=args.map,
        profile=target.profile or d.file.client_zenoh, credentials=target.credentials or d.credentials(args.credentials),
        identity=args.identity,
        keys=keys, alive=alive,
        ready=lambda s: print(f"foxglove: ws://{f'[{host}]' if ':' in host else host}:{s.port} (open it in Foxglove: Open connection, Foxglove WebSocket)", flush=True),
    )  # fmt: skip
