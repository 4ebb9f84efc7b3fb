"""``opportune attach``: start more layers next to a deployment that is running.

The file is a deployment file (its ``[[peers]]``, usually ``kind = "layer"``
entries); nothing of the running deployment is restarted or told.  The
attached peers connect to this command's own session, which connects to the
running deployment's endpoint, so gossip joins them all; each peer is ready
once its liveliness token is up, as under ``opportune up``.

They must run on the running deployment's mission clock: its state file
gives it, else its launcher tells it (``srv/clock``, the epoch moved onto
this machine's wall clock), else it is read off the robot's state
(``data/state`` carries the mission time ``t_s``, published every half
second) given the clock's speed (``--speed``, which must be the deployment's;
default the file's): at most one mission second late, the resolution of ``t_s``.
"""

from __future__ import annotations

import argparse
import queue
import sys
import time

import zenoh

from opportune.components.errors import InputError
from opportune.components.exits import EXIT_FAILED
from opportune.components.runtime.session import open_session
from opportune.components.runtime.timeofday import MissionDay
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.common import Error
from opportune.schemas.keys import Keys
from opportune.schemas.state import RobotState

from .arguments import positive_seconds, robot_name, zenoh_endpoint


def running_clock(
    robot: str,
    connect: list[str],
    speed: float,
    timeout_s: float,
    profile: str = "client",
    credentials: str = "",
    identity: str = "launcher",
    state_of: str | None = None,
) -> tuple[float, MissionDay | None]:
    """The mission epoch of the deployment running ``robot`` and its building's day: as its
    launcher tells them (srv/clock), else the epoch off one state of robot ``state_of`` (default
    ``robot``; a fleet's namespace has none of its own) and no day."""
    from .client import Client, Told

    with Client(robot, connect, timeout_s, profile=profile, credentials=credentials, identity=identity) as client:
        told = client.clock()
    if isinstance(told, Told) and told.clock.speed == speed:
        return told.clock.epoch, told.day
    return running_epoch(state_of or robot, connect, speed, timeout_s, profile, credentials, identity), None


def running_epoch(
    robot: str,
    connect: list[str],
    speed: float,
    timeout_s: float,
    profile: str = "client",
    credentials: str = "",
    identity: str = "launcher",
) -> float:
    """The mission epoch of the deployment running ``robot``, from one robot state.

    Under a security profile the session is the launcher's (``identity``): a
    client may not read the robot's state."""
    states: queue.Queue[tuple[float, zenoh.Sample]] = queue.Queue()
    key = Keys(robot).of(topics.STATE)
    with open_session(profile, connect=connect, credentials=credentials, identity=identity) as session:
        sub = session.declare_subscriber(key, lambda s: states.put((time.time(), s)))
        deadline = time.monotonic() + timeout_s
        try:
            while True:
                try:
                    wall, sample = states.get(timeout=max(0.01, deadline - time.monotonic()))
                except queue.Empty:
                    raise InputError(
                        Error(
                            code="no_deployment",
                            detail=f"no robot state within {timeout_s:.0f} s: is a deployment of robot "
                            f"{robot!r} running at {' '.join(connect)}?",
                            where=key,
                        )
                    ) from None
                try:
                    state = decode(sample.payload.to_bytes(), RobotState)
                except DecodeError:
                    continue  # not a state we can read: wait for the next one
                return wall - state.t_s / speed
        finally:
            sub.undeclare()


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    a = sub.add_parser(
        "attach", help="start the peers of a file (new layers) next to a running deployment, until Ctrl-C"
    )
    a.add_argument(
        "file",
        help="a deployment file listing the peers to attach, or a built-in name (navigation)",
    )
    a.add_argument(
        "--deployment",
        metavar="NAME",
        help="the running deployment to attach to (default: the one running here)",
    )
    a.add_argument(
        "--robot", type=robot_name, help="the running deployment's robot namespace (default: $OPPORTUNE_ROBOT, else its own)"
    )
    a.add_argument(
        "--connect",
        action="append",
        type=zenoh_endpoint,
        metavar="ENDPOINT",
        help="the running deployment's endpoint (default: $OPPORTUNE_CONNECT, else where the one running "
        "here listens)",
    )
    a.add_argument(
        "--speed",
        type=positive_seconds,
        help="the running deployment's clock speed (default: its own, as its state file says, else the file's)",
    )
    a.add_argument(
        "--timeout",
        type=positive_seconds,
        default=10.0,
        metavar="S",
        help="how long to wait for its state, without a state file (default 10)",
    )
    a.add_argument(
        "--credentials", metavar="DIR", help="under a security profile: its folder (default: the file's)"
    )
    a.set_defaults(run=_attach)


def _attach(args: argparse.Namespace) -> int:
    from opportune.components.runtime.signals import stop_on_signals

    from .deployment import find_deployment
    from .discovery import resolve, robot_from_env
    from .failures import stopped
    from .launch import Launch, LaunchError

    deployment = find_deployment(args.file)
    # the deployment to join: found as clients find it (its state file gives the exact clock)
    target = resolve(
        deployment=args.deployment, robot=args.robot, connect=args.connect, profile="", credentials=""
    )
    connect, running = target.connect, target.running
    robot = target.robot if running is not None or args.robot or robot_from_env() else deployment.robot
    speed = args.speed or (running.speed if running else deployment.file.speed)
    stop = stop_on_signals()
    credentials = deployment.credentials(args.credentials)
    if running is not None and running.epoch and speed == running.speed:
        epoch = running.epoch
    else:
        epoch, _ = running_clock(robot, connect, speed, args.timeout, deployment.file.client_zenoh, credentials)
    launch = Launch(
        deployment,
        credentials=args.credentials,
        speed=speed,
        port=0,
        robot=robot,
        echo=lambda line: print(line, flush=True),
        connect=connect,
        epoch=epoch,
        answers_clock=False,  # the running deployment's launcher tells its clock and day
    )
    try:
        launch.start(stop)  # a Ctrl-C ends the wait for the peers, and a second one hurries their stop
    except LaunchError as exc:
        print(f"error: attach failed: {exc}", file=sys.stderr)
        launch.close()
        return EXIT_FAILED
    names = ", ".join(f"{p.name} (pid {p.process.pid})" for p in launch.peers)
    launch.say(f"attached {names} to robot {robot} at {' '.join(connect)}; Ctrl-C detaches")
    failure = launch.wait(stop)
    if failure:
        launch.say(f"error: {failure}", err=True)
    return stopped(launch.close(), failure)
