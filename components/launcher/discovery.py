"""Finding a running deployment: the state files ``opportune up`` leaves, and which one a client means.

``opportune up`` writes one small JSON file per deployment and robot in the
runtime folder (``runtime/datadir.py``: ``$OPPORTUNE_RUNTIME_DIR``, else
``$XDG_RUNTIME_DIR/opportune``, else ``<temp>/opportune-<uid>``), named
``<deployment>-<robot>.json``: where it can be reached, its Zenoh profile,
its mission clock and time of day, its logs.  It removes the file when it
stops; a file whose launcher is gone (killed) is ignored and removed.

A client (``submit``, ``status``, ``observe``, ``attach``, ``logs`` ...) takes,
in this order: ``--connect`` / ``--robot``; ``$OPPORTUNE_CONNECT`` /
``$OPPORTUNE_ROBOT``; the one running deployment that matches ``--deployment``
and the robot; else, for a deployment named with ``--deployment`` that is not
running here, its file's fixed port.  Two matching deployments are never
guessed between: on a terminal the client asks which, otherwise it stops
with both named.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import msgspec

from opportune.components.errors import InputError, Unreachable
from opportune.components.runtime.datadir import runtime_dir
from opportune.components.runtime.timeofday import MissionDay
from opportune.schemas.common import Error

from .arguments import robot_name, zenoh_endpoint

if TYPE_CHECKING:
    from .deployment import Deployment
    from .launch import Launch

CONNECT_ENV = "OPPORTUNE_CONNECT"
ROBOT_ENV = "OPPORTUNE_ROBOT"


def robot_from_env() -> str | None:
    """``$OPPORTUNE_ROBOT``, checked as ``--robot`` is: a value no key can hold is bad input naming
    the variable (it was a ValueError traceback out of the key builder)."""
    value = os.environ.get(ROBOT_ENV) or None
    if value is not None:
        _checked(robot_name, value, ROBOT_ENV)
    return value


def _checked(check: Callable[[str], str], value: str, variable: str) -> None:
    """An environment variable's value checked as its option's is (:mod:`.arguments`), said as bad
    input naming the variable."""
    try:
        check(value)
    except argparse.ArgumentTypeError as exc:
        raise InputError(Error(code="invalid_field", where=f"${variable}", detail=str(exc))) from None


class Running(msgspec.Struct, kw_only=True):
    """One running deployment, as its launcher wrote it (unknown fields of a newer version pass)."""

    deployment: str  # its name, the file's stem (office)
    source: str  # the file it was started from
    robot: str  # its namespace
    robots: list[str]  # every namespace it runs (a fleet's robots too)
    endpoint: str  # where a client connects
    pid: int  # the launcher's process
    client_zenoh: str = "client"
    credentials: str = ""
    host: str | None = None  # a deployment over hosts: this launcher's host
    epoch: float = 0.0
    speed: float = 1.0
    timezone: str = "UTC"
    origin: float = 0.0  # the POSIX time mission time 0 stands for
    stated: bool = False  # ... as the deployment file stated it (mission_start)
    logs: str = ""  # the folder of its peers' log files
    recording: str = ""  # the recorder's file, when the launcher named it
    data_dir: str = ""
    started: float = 0.0  # wall time the launcher started

    @property
    def day(self) -> MissionDay:
        return MissionDay(origin=self.origin, timezone=self.timezone, speed=self.speed, stated=self.stated)

    @property
    def label(self) -> str:
        return f"{self.deployment} (robot {self.robot}, {self.endpoint}, pid {self.pid})"


def state_path(deployment: str, robot: str, host: str | None = None, folder: Path | None = None) -> Path:
    """``<deployment>-<robot>.json`` (``-<host>`` too for one host's launcher of a deployment over hosts)."""
    return (folder or runtime_dir()) / f"{deployment}-{robot}{f'-{host}' if host else ''}.json"


def write_state(state: Running, folder: Path | None = None) -> Path:
    """Write (atomically) the state file of a deployment that is up."""
    path = state_path(state.deployment, state.robot, state.host, folder)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(msgspec.json.encode(state))
    tmp.replace(path)
    return path


def remove_state(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        path.unlink()


@contextlib.contextmanager
def announced(launch: Launch) -> Iterator[Path]:
    """The deployment's state file while it is up (``up``, ``demo``): clients find it by it."""
    assert launch.clock is not None and launch.day is not None
    d = launch.deployment
    robots = list(dict.fromkeys([launch.robot, *(p.robot for p in d.file.peers if p.robot)]))
    path = write_state(
        Running(
            deployment=d.name,
            source=d.source,
            robot=launch.robot,
            robots=robots,
            endpoint=launch.endpoint,
            pid=os.getpid(),
            client_zenoh=d.file.client_zenoh,
            credentials=launch.credentials,
            host=launch.host,
            epoch=launch.clock.epoch,
            speed=launch.clock.speed,
            timezone=launch.day.timezone,
            origin=launch.day.origin,
            stated=launch.day.stated,
            logs=str(launch.logs or ""),
            recording=str(launch.recording or ""),
            data_dir=str(launch.data or ""),
            started=time.time(),
        )
    )
    try:
        yield path
    finally:
        remove_state(path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def running(folder: Path | None = None) -> list[Running]:
    """The deployments running now, oldest first (stale files are removed)."""
    found = []
    for path in sorted((folder or runtime_dir()).glob("*.json")):
        try:
            state = msgspec.json.decode(path.read_bytes(), type=Running)
        except (OSError, msgspec.DecodeError, msgspec.ValidationError):
            continue  # being written, or not ours
        if not _alive(state.pid):
            remove_state(path)
            continue
        found.append(state)
    return sorted(found, key=lambda s: s.started)


def already_running(deployment: str, robot: str, folder: Path | None = None) -> Running | None:
    return next(
        (
            r
            for r in running(folder)
            if r.deployment == deployment and r.robot == robot and r.pid != os.getpid()
        ),
        None,
    )


@dataclass(frozen=True)
class Target:
    """What a client connects to."""

    robot: str
    connect: list[str]
    profile: str
    credentials: str
    running: Running | None  # the state file it came from, if any

    @property
    def day(self) -> MissionDay | None:
        return self.running.day if self.running is not None else None


def _stem(reference: str) -> str:
    return Path(reference).stem


def _endpoints(text: str) -> list[str]:
    """``$OPPORTUNE_CONNECT``'s endpoints (spaces or commas between), each checked as ``--connect``
    is: one that cannot be an endpoint is bad input naming the variable, not Zenoh's error."""
    endpoints = [e for e in text.replace(",", " ").split() if e]
    for endpoint in endpoints:
        _checked(zenoh_endpoint, endpoint, CONNECT_ENV)
    return endpoints


def choose(
    candidates: list[Running],
    ask: Callable[[list[Running]], Running | None] | None,
) -> Running:
    """One of two or more running deployments: asked on a terminal, never guessed."""
    chosen = ask(candidates) if ask is not None else None
    if chosen is not None:
        return chosen
    names = "; ".join(r.label for r in candidates)
    raise InputError(
        Error(
            code="ambiguous_deployment",
            detail=f"{len(candidates)} deployments are running: {names}. "
            "Say which with --deployment NAME and/or --robot ROBOT",
            where="--deployment",
        )
    )


def ask_on_terminal(candidates: list[Running]) -> Running | None:
    """Ask which deployment on a terminal; None when stdin is not one (a script)."""
    if not (sys.stdin.isatty() and sys.stderr.isatty()):
        return None
    print("more than one deployment is running:", file=sys.stderr)
    for k, r in enumerate(candidates, 1):
        print(f"  {k}) {r.label}", file=sys.stderr)
    while True:
        try:
            answer = input(f"which one? [1-{len(candidates)}] ").strip()
        except EOFError:
            return None
        if answer.isdigit() and 1 <= int(answer) <= len(candidates):
            return candidates[int(answer) - 1]


def resolve(
    *,
    deployment: str | None = None,
    robot: str | None = None,
    connect: list[str] | None = None,
    profile: str | None = None,
    credentials: str | None = None,
    ask: Callable[[list[Running]], Running | None] | None = ask_on_terminal,
    folder: Path | None = None,
) -> Target:
    """Which deployment a client means (see the module's docstring for the order); ``credentials``
    given under a client profile that reads none are said in a warning, as ``opportune up`` says them."""
    target = _resolve(deployment, robot, connect, profile, credentials, ask, folder)
    if credentials:
        from opportune.components.runtime.session import warn_unused_credentials

        if profile:
            of = "(--zenoh)"
        elif target.running is not None:
            of = f"(client_zenoh of {target.running.source})"
        else:
            of = f"(client_zenoh of deployment {deployment or 'office'})"
        warn_unused_credentials(credentials, target.profile, of)
    return target


def _resolve(
    deployment: str | None,
    robot: str | None,
    connect: list[str] | None,
    profile: str | None,
    credentials: str | None,
    ask: Callable[[list[Running]], Running | None] | None,
    folder: Path | None,
) -> Target:
    robot = robot or robot_from_env()
    connect = list(connect or _endpoints(os.environ.get(CONNECT_ENV, "")))
    candidates = [
        r
        for r in running(folder)
        if (deployment is None or r.deployment == _stem(deployment))
        and (robot is None or robot in r.robots)
        and (not connect or r.endpoint in connect)
    ]
    if connect:  # an endpoint given: a state file only fills in what it knows
        state = candidates[0] if len(candidates) == 1 else None
        if state is None and robot is None:
            robot = _file(deployment or "office").robot
        return _target(
            state, robot or (state.robot if state else "robot"), connect, profile, credentials, deployment
        )
    if len(candidates) > 1:
        state = choose(candidates, ask)
    elif candidates:
        state = candidates[0]
    elif deployment is not None:  # not running here: its file's fixed port (another host's, say)
        d = _file(deployment)
        if not d.file.port:
            raise Unreachable(
                Error(
                    code="not_running",
                    detail=f"deployment {d.name} is not running here (no state file in {folder or runtime_dir()}) "
                    "and its file names no fixed port: start it with `opportune up "
                    f"{deployment}`, or give --connect",
                    where="--deployment",
                )
            )
        from opportune.components.runtime.session import scheme

        return _target(
            None,
            robot or d.robot,
            [f"{scheme(d.file.zenoh)}/127.0.0.1:{d.file.port}"],
            profile,
            credentials,
            deployment,
        )
    else:
        others = running(folder)
        hint = f" (running: {'; '.join(r.label for r in others)})" if others else ""
        raise Unreachable(
            Error(
                code="not_running",
                detail=f"no deployment{f' of robot {robot!r}' if robot else ''} is running here{hint}: "
                "start one with `opportune up office`, or give --connect ENDPOINT",
                where=str(folder or runtime_dir()),
            )
        )
    return _target(state, robot or state.robot, [state.endpoint], profile, credentials, deployment)


def _file(reference: str) -> Deployment:
    from .deployment import find_deployment

    return find_deployment(reference)


def _target(
    state: Running | None,
    robot: str,
    connect: list[str],
    profile: str | None,
    credentials: str | None,
    deployment: str | None,
) -> Target:
    if state is not None:
        return Target(
            robot=robot,
            connect=connect,
            profile=profile or state.client_zenoh,
            credentials=credentials if credentials is not None else state.credentials,
            running=state,
        )
    if profile is None or credentials is None:
        d = _file(deployment or "office")
        profile = profile or d.file.client_zenoh
        credentials = credentials if credentials is not None else d.credentials()
    return Target(robot=robot, connect=connect, profile=profile, credentials=credentials, running=None)
