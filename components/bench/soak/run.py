"""One soak: a fleet runs days of random mornings at a high speed, peers killed and the disk
filled on the way, every process measured as it goes.

The deployment is written for the run (:func:`soak_toml`): ``robots`` robots
and a fleet layer over them (deploy/fleet.toml's layers), every peer restarted
on failure, a recorder for the whole network with the bounds of a long run
(split, retention, floor), and the journals and recordings in ``data``.  The
plan's requests (:mod:`.plan`) are asked on the fleet's ``srv/user`` by the
soak's own users (:mod:`.client`), who keep every reply.  A
dashboard is attached as its own process, since a page left open for weeks is
what a deployment has.  Outside observers (one per namespace,
:class:`~opportune.components.bench.chaos.observer.Observer`) see every
request, reply and status; the soak also follows the fleet's assignments and
every robot's pool (:class:`.holders.Holders`).

Every ``sample_s`` wall seconds it reads each process's RSS, open files and
threads (:mod:`.probe`) and the recordings' and journals' sizes.  At the end
the chaos checks judge the fleet's tasks (:func:`~opportune.components.bench.chaos.checks.check`:
``vanished`` is a task lost, ``kept_word`` a reply contradicted, ``ended`` a
task not ended with a reason) and each robot (``one_at_a_time``); a fleet
task in two robots' pools at once is held twice.
"""

from __future__ import annotations

import collections
import contextlib
import errno
import os
import random
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from opportune.components.bench.chaos.checks import Seen, check
from opportune.components.bench.chaos.observer import Observer
from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.launch import Launch
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.events import Event, Failure, Opportunity
from opportune.schemas.fleet import Assignment
from opportune.schemas.pool import Snapshot, TaskPool
from opportune.schemas.requests import Accepted, Rejected

from .client import Users
from .holders import Holders
from .plan import DAY_S, SoakPlan
from .probe import folder_bytes, usage

SETTLE_S = 4 * 3600  # mission seconds after the last request: every window of it over
SPACE = "recording_space"  # the recorder's stop and start (components/recorder/peer.py)


@dataclass
class Sample:
    wall_s: float
    mission_s: float
    peers: dict[str, tuple[int, int, int]]  # label -> (RSS KiB, open files, threads)
    recordings: int  # bytes
    recording_files: int
    journal: int  # bytes
    free: int  # bytes free on the data folder's disk


@dataclass
class SoakResult:
    plan: SoakPlan
    robots: int
    speed: float
    samples: list[Sample] = field(default_factory=list)
    kills: list[dict[str, Any]] = field(default_factory=list)
    disk: list[dict[str, Any]] = field(default_factory=list)  # the full disk: when, what was free
    recorder_said: list[str] = field(default_factory=list)  # its stops and starts on data/events
    accepted: int = 0
    outcomes: dict[str, int] = field(default_factory=dict)
    lost: list[str] = field(default_factory=list)
    not_ended: list[str] = field(default_factory=list)
    contradicted: list[str] = field(default_factory=list)
    held_twice: list[str] = field(default_factory=list)
    two_at_once: list[str] = field(default_factory=list)
    robot_lost: list[str] = field(default_factory=list)  # a robot's own task layer lost a task of its user layer
    robot_contradicted: list[str] = field(default_factory=list)
    refused_storage: int = 0  # requests refused with storage_unavailable (the full disk)
    asked: int = 0  # requests the soak's users asked (submits and cancels)
    refusals: list[str] = field(default_factory=list)  # the first refusals, each with why
    replies: dict[str, int] = field(default_factory=dict)  # what they were told: accepted, each refusal's code
    ended: str = ""
    failure: str | None = None
    wall_s: float = 0.0
    mission_s: float = 0.0
    data_on: str = ""  # what the data folder is on (a tmpfs of N MiB, or the machine's disk)
    namespace: str = ""
    logs: dict[str, list[str]] = field(default_factory=dict)


def soak_toml(data: Path, robots: int, speed: float, namespace: str) -> str:
    """The soak's deployment file."""
    names = ", ".join(f'"{namespace}r{k}"' for k in range(1, robots + 1))
    return f"""# written by opportune bench soak
description = "opportune bench soak: a fleet of {robots} for days of random mornings"
robot = "{namespace}"
speed = {speed}
port = 0
zenoh = "peer"
restart = "on-failure"
max_restarts = 1000
restart_backoff_s = 0.1
mission_start = "08:00"

[recording]
max_file_mib = 4
max_file_minutes = 0.5
keep_files = 4
keep_days = 0
min_free_mib = 4

[[peers]]
name = "recorder"
kind = "recorder"
config = {{ keys = ["opportune/**"], alive = ["opportune/*/alive/*"], folder = "{data / "recordings"}" }}

[[peers]]
name = "user"
kind = "fleet"
config = {{ map = "office", policy = "cost" }}

[robots]
names = [{names}]
starts = ["Home", "Lab", "MailRoom"]

[[robots.peers]]
name = "scheduler"
kind = "scheduler"
[[robots.peers]]
name = "subtask"
kind = "subtask"
config = {{ map = "office" }}
[[robots.peers]]
name = "task"
kind = "task"
config = {{ map = "office", options = {{ time_limit_s = 0.5, gap = 0.05 }}, journal_folder = "{data / "journal"}" }}
[[robots.peers]]
name = "user"
kind = "user"
"""


class Ballast:
    """A file that fills the data folder's disk to its last byte, and goes again."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / "ballast.fill"
        self.full = False

    def fill(self) -> int:
        """Write until the disk refuses; the bytes written."""
        written = 0
        with open(self.path, "ab", buffering=0) as f:  # unbuffered: close() has nothing left to write
            for block in (1 << 20, 1 << 12, 1):
                data = b"\0" * block
                while True:
                    try:
                        f.write(data)
                    except OSError as exc:
                        if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
                            raise
                        break
                    written += block
        self.full = True
        return written

    def empty(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        self.full = False


class Dashboard:
    """``opportune dashboard`` attached to the soak, as its own process."""

    def __init__(self, deployment: Path, endpoint: str, namespace: str) -> None:
        cmd = [sys.executable, "-m", "opportune.components.cli", "dashboard", "--deployment", str(deployment),
               "--robot", namespace, "--connect", endpoint, "--http", "127.0.0.1:0"]  # fmt: skip
        self.lines: list[str] = []
        self.process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line.rstrip())
            del self.lines[:-200]

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.process.kill()


def soak(plan: SoakPlan, robots: int, speed: float, data: Path, *, sample_s: float = 1.0,
         limit_s: float = 3600.0, dashboard: bool = True, say: Any = print) -> SoakResult:  # fmt: skip
    """Run the plan; every figure in the result."""
    result = SoakResult(plan=plan, robots=robots, speed=speed)
    namespace = f"soak{os.getpid()}"
    result.namespace = namespace
    data.mkdir(parents=True, exist_ok=True)
    deployment_file = data / "soak.toml"
    deployment_file.write_text(soak_toml(data, robots, speed, namespace), encoding="utf-8")
    deployment = load_deployment(deployment_file)
    launch = Launch(deployment, port=0, echo=None)
    robot_names = [f"{namespace}r{k}" for k in range(1, robots + 1)]
    holders = Holders()
    lock = threading.Lock()
    ballast = Ballast(data)
    board: Dashboard | None = None
    started = time.monotonic()
    finals: dict[str, Snapshot | None] = {}
    with contextlib.ExitStack() as stack:
        fleet = stack.enter_context(Observer(namespace, launch.endpoint, profile=deployment.file.zenoh))
        per_robot = {r: stack.enter_context(Observer(r, launch.endpoint, profile=deployment.file.zenoh))
                     for r in robot_names}  # fmt: skip
        assert fleet.session is not None
        entities = _follow(fleet.session, namespace, robot_names, holders, lock, result)
        users = Users(fleet.session, namespace, list(plan.scenario.events))
        stack.callback(users.close)
        try:
            launch.start()
            assert launch.clock is not None
            if dashboard:
                board = Dashboard(deployment_file, launch.endpoint, namespace)
            result.ended, result.failure = _drive(launch, plan, users, ballast, board, data, sample_s, limit_s,
                                                  started, fleet, result, say)  # fmt: skip
            finals[namespace] = fleet.snapshot(timeout_s=5.0)
            for r, obs in per_robot.items():
                finals[r] = obs.snapshot(timeout_s=5.0)
        except Exception as exc:  # a launch that failed is the run's failure, with the peers' output
            result.failure = f"{type(exc).__name__}: {exc}"
        finally:
            ballast.empty()
            result.wall_s = time.monotonic() - started
            clock = launch.clock
            if board is not None:
                board.stop()
                result.logs["dashboard"] = board.lines[-40:]
            launch.close()
            result.logs.update({p.name: list(p.output)[-40:] for p in launch.peers})
            for e in entities:
                with contextlib.suppress(Exception):
                    e.undeclare()
        if clock is None:
            return result
        result.mission_s = clock.now()
        told = users.replies()
        result.asked = len(told)
        result.replies = dict(collections.Counter(_reply_kind(t.reply) for t in told))
        result.refusals = [f"{t.name} at {t.at_s / 3600:.2f} h: " + "; ".join(f"{e.code}: {e.detail}" for e in t.reply.errors)
                           for t in told if isinstance(t.reply, Rejected)][:30]  # fmt: skip
        replies = [Seen(t=t.at_s, message=t.reply) for t in told if isinstance(t.reply, (Accepted, Rejected))]
        _judge(result, [*fleet.seen(clock), *replies], finals.get(namespace),
               {r: o.seen(clock) for r, o in per_robot.items()}, finals)  # fmt: skip
    with lock:
        result.held_twice = list(holders.twice)
    return result


def _follow(session: zenoh.Session, namespace: str, robots: list[str], holders: Holders, lock: threading.Lock,
            result: SoakResult) -> list[Any]:  # fmt: skip
    """Subscribers to the fleet's assignments, every robot's pool, the recorder's events."""

    def on_assignment(sample: zenoh.Sample) -> None:
        with contextlib.suppress(DecodeError), lock:
            holders.assignment(decode(sample.payload.to_bytes(), Assignment))

    def on_pool(robot: str) -> Any:
        def on(sample: zenoh.Sample) -> None:
            with contextlib.suppress(DecodeError), lock:
                holders.pool(robot, decode(sample.payload.to_bytes(), TaskPool))

        return on

    def on_event(sample: zenoh.Sample) -> None:
        with contextlib.suppress(DecodeError):
            event = decode(sample.payload.to_bytes(), Event)
            if isinstance(event, (Failure, Opportunity)) and event.parameter == SPACE:
                result.recorder_said.append(f"{type(event).__name__.lower()} at {event.t_s} s: {event.detail}")

    entities = [session.declare_subscriber(f"opportune/{namespace}/{topics.ASSIGNMENTS.pattern}", on_assignment),
                session.declare_subscriber(f"opportune/{namespace}/{topics.EVENTS.pattern}", on_event)]  # fmt: skip
    entities += [session.declare_subscriber(f"opportune/{r}/{topics.POOL.pattern}", on_pool(r)) for r in robots]
    return entities


def _drive(launch: Launch, plan: SoakPlan, users: Users, ballast: Ballast, board: Dashboard | None, data: Path,
           sample_s: float, limit_s: float, started: float, fleet: Observer, result: SoakResult,
           say: Any) -> tuple[str, str | None]:  # fmt: skip
    assert launch.clock is not None
    clock = launch.clock
    pending = list(plan.kills)
    next_sample = 0.0
    next_day = DAY_S
    end_s = plan.last_s + SETTLE_S
    while True:
        failure = launch.check()
        if failure is not None:
            return "failed", failure
        now = clock.now()
        users.due(now)
        if pending and now >= pending[0].at_s and not launch.restarts.pending():
            _kill(launch, pending.pop(0), now, result, result.namespace)
        if plan.full_disk is not None:
            start, stop = plan.full_disk
            if start <= now < stop and not ballast.full:
                free = os.statvfs(data).f_bavail * os.statvfs(data).f_frsize
                written = ballast.fill()
                result.disk.append({"filled_at_s": round(now), "free_before": free, "ballast": written})
                say(f"  {now / 3600:6.1f} h: the disk filled ({written >> 20} MiB of ballast)")
            elif now >= stop and ballast.full:
                ballast.empty()
                result.disk.append({"emptied_at_s": round(now)})
                say(f"  {now / 3600:6.1f} h: the disk emptied")
        if time.monotonic() >= next_sample:
            next_sample = time.monotonic() + sample_s
            result.samples.append(_sample(launch, board, data, time.monotonic() - started, now))
        if now >= next_day:
            last = result.samples[-1] if result.samples else None
            say(f"  day {int(next_day // DAY_S)} over after {time.monotonic() - started:.0f} s"
                + (f"; recordings {last.recordings >> 10} KiB in {last.recording_files} files, "
                   f"journals {last.journal >> 10} KiB" if last else ""))  # fmt: skip
            next_day += DAY_S
        if time.monotonic() - started > limit_s:
            return "time up", None
        if now >= end_s and not pending and not launch.restarts.pending():
            snap = fleet.snapshot(timeout_s=2.0)
            if snap is not None and all(p.state in ("done", "cancelled", "rejected") for p in snap.pool.tasks):
                return "quiet", None
        time.sleep(0.02)


def _kill(launch: Launch, kill: Any, now: float, result: SoakResult, namespace: str) -> None:
    # the plan names a robot's peers r1/task...; the launcher, <namespace>r1/task
    label = f"{namespace}{kill.peer}" if "/" in kill.peer else kill.peer
    victim = next((p for p in launch.peers if p.name == label), None)
    if victim is None or victim.process.poll() is not None:
        result.kills.append({"peer": kill.peer, "at_s": round(now), "skipped": "not running"})
        return
    wall = time.time()
    os.kill(victim.process.pid, signal.SIGKILL)
    result.kills.append({"peer": kill.peer, "at_s": round(now), "planned_s": kill.at_s, "wall": wall})


def _sample(launch: Launch, board: Dashboard | None, data: Path, wall_s: float, mission_s: float) -> Sample:
    peers: dict[str, tuple[int, int, int]] = {}
    # labels without the run's namespace: r1/task, user (the fleet), recorder
    processes = [(p.name.removeprefix(launch.robot), p.process.pid) for p in launch.peers if p.process.poll() is None]
    if board is not None and board.process.poll() is None:
        processes.append(("dashboard", board.process.pid))
    for label, pid in processes:
        u = usage(pid)
        if u is not None:
            peers[label] = (u.rss_kib, u.open_files, u.threads)
    st = os.statvfs(data)
    recordings = data / "recordings"
    return Sample(
        wall_s=round(wall_s, 2), mission_s=round(mission_s), peers=peers,
        recordings=folder_bytes(recordings, "*.mcap"), recording_files=len(list(recordings.glob("*.mcap"))),
        journal=folder_bytes(data / "journal"), free=st.f_bavail * st.f_frsize,
    )  # fmt: skip


def _judge(result: SoakResult, fleet_seen: list[Any], fleet_final: Snapshot | None,
           robots_seen: dict[str, list[Any]], robots_final: dict[str, Snapshot | None]) -> None:  # fmt: skip
    verdict = check(fleet_seen, fleet_final, subtask_peer="(none)")  # the fleet's namespace runs no robot
    result.accepted = len(verdict.accepted)
    result.outcomes = dict(verdict.outcomes)
    result.lost = [str(f) for f in verdict.of("vanished")]
    result.not_ended = [str(f) for f in verdict.of("ended")]
    result.contradicted = [str(f) for f in verdict.of("kept_word")]
    for robot, seen in robots_seen.items():
        v = check(seen, robots_final.get(robot))
        result.two_at_once += [f"{robot}: {f}" for f in v.of("one_at_a_time")]
        result.robot_lost += [f"{robot}: {f}" for f in v.of("vanished")]
        result.robot_contradicted += [f"{robot}: {f}" for f in v.of("kept_word")]
    result.refused_storage = sum(
        1 for s in fleet_seen
        if isinstance(s.message, Rejected) and any(e.code == "storage_unavailable" for e in s.message.errors)
    )  # fmt: skip


def _reply_kind(reply: Any) -> str:
    if isinstance(reply, Accepted):
        return "accepted"
    if isinstance(reply, Rejected):
        return "rejected: " + ",".join(sorted({e.code for e in reply.errors}))
    return f"no answer: {getattr(reply, 'code', reply)}"


def victims_of(robots: int) -> list[str]:
    """What a soak may kill: the fleet layer (``user``), the recorder, each robot's layers (``r1/task``)."""
    return ["user", "recorder", *[f"r{k}/{p}" for k in range(1, robots + 1) for p in ("task", "subtask", "user", "scheduler")]]


def seed_of(seed: int | None) -> int:
    return seed if seed is not None else random.SystemRandom().randrange(1_000_000)
