"""The chaos test: kill peers with SIGKILL at random moments of a busy mission, then check.

One run launches a deployment whose peers restart on failure (``deploy/chaos.toml``:
its world plays ``deploy/scenarios/chaos.toml``), watches it from an
:class:`~.observer.Observer` of its own, and kills each peer of its list
once, at a mission time drawn from a seeded generator between the first
request and the scenario's last event (one victim at a time: the next is
killed only once the previous one is running again).  When the scenario has
played, every task in the task layer's pool is over and the robot is idle (or
when the run's time is up), it asks the task layer for a snapshot and hands
everything seen to :func:`~opportune.components.bench.chaos.checks.check`.

Used by ``opportune bench chaos`` (``bench/chaos_bench.py``) and by
``tests/integration/test_chaos.py``.  Each kill is reported with what the
robot was doing, how long the launcher took to notice it and to have the
peer running again (its :class:`~opportune.components.launcher.restart.Restart` record).  What to kill and when, and what a run may miss, is :mod:`.plan`.
"""

from __future__ import annotations

import math
import os
import random
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from opportune.components.bench.chaos.checks import Verdict, check
from opportune.components.launcher.deployment import Deployment
from opportune.components.launcher.launch import Launch
from opportune.components.world.scenario import Scenario, Submission, find_scenario
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Submit

from .observer import Observer
from .plan import Kill, kill_moments, unheard

TERMINAL = {"done", "cancelled", "rejected"}
SETTLE_S = 1.5  # real seconds the end must hold (statuses catch up) before the final snapshot
POLL_S = 0.5  # real seconds between snapshots while waiting for the end


@dataclass
class RunResult:
    number: int
    seed: int
    victims: list[str]
    kills: list[Kill] = field(default_factory=list)
    verdict: Verdict | None = None
    failure: str | None = None  # the deployment failed (a peer out of restarts), or did not start
    ended: str = ""  # how the run ended: "quiet" (every task over, robot idle) or "time up"
    mission_s: float = 0.0
    wall_s: float = 0.0
    submissions: int = 0  # Submit requests the user layer got
    repeated: int = (
        0  # ... of which the same request as an earlier one (a restarted world's scenario starts over)
    )
    scenario_requests: int = 0
    undecodable: list[str] = field(default_factory=list)
    # the scenario's submissions that no user layer heard: explained by the world's
    # documented behaviour (a restarted world does not play what was due before it
    # started), or missing: a failed check
    explained: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    recordings: list[str] = field(default_factory=list)  # each recording file of the run, as read back
    logs: dict[str, list[str]] = field(default_factory=dict)  # each peer's last output, for a failure

    @property
    def ok(self) -> bool:
        return self.failure is None and self.verdict is not None and self.verdict.ok and not self.missing


def chaos_deployment(deployment: Deployment, folder: Path | None) -> Deployment:
    """``deployment`` with every peer restarted on failure; its recorder's files and
    its task layer's journal in ``folder`` (None: where the deployment keeps them)."""
    peers = []
    for p in deployment.file.peers:
        if folder is not None and p.kind == "recorder":
            p = msgspec.structs.replace(p, config={**p.config, "folder": str(folder)})
        if folder is not None and p.kind == "task":
            p = msgspec.structs.replace(p, config={**p.config, "journal_folder": str(folder)})
        peers.append(msgspec.structs.replace(p, restart="on-failure"))
    file = msgspec.structs.replace(deployment.file, peers=peers, port=0)
    return msgspec.structs.replace(deployment, file=file)


def _scenario(deployment: Deployment) -> Scenario:
    world = next((p for p in deployment.file.peers if p.kind == "world"), None)
    if world is None:
        raise ValueError(f"{deployment.source}: a chaos run needs a world peer playing a scenario")
    return find_scenario(str(world.config["scenario"]))


def run_once(
    deployment: Deployment,
    victims: Sequence[str],
    *,
    number: int = 1,
    seed: int = 0,
    limit_s: float = 120.0,
    near_requests: bool = False,
) -> RunResult:
    """One run: launch, kill ``victims`` at random moments (``near_requests``: just
    after a request's time), wait for the end, check."""
    scenario = _scenario(deployment)
    unknown = [v for v in victims if v not in {p.name for p in deployment.file.peers}]
    if unknown:
        raise ValueError(f"{deployment.source} has no peer named {', '.join(unknown)}")
    rng = random.Random(f"chaos {seed} run {number}")  # a string seed is hashed: runs draw apart
    result = RunResult(
        number=number,
        seed=seed,
        victims=list(victims),
        kills=kill_moments(victims, scenario, rng, near_requests),
        scenario_requests=scenario.requests,
    )
    latest_end = max(
        (e.request.latest_end_s for e in scenario.events if isinstance(e, Submission)), default=0
    )
    give_up_s = max(scenario.last_s, latest_end) + 900  # mission seconds: every window long over
    launch = Launch(deployment, robot=f"chaos-{os.getpid()}-{number}", port=0, echo=None)
    started = time.monotonic()
    final: Snapshot | None = None
    # the deployment's peer profile, not its client one: the observer opens before the launcher
    # listens, and a Zenoh client opens only once connected (a peer comes up and keeps trying)
    with Observer(launch.robot, launch.endpoint, profile=deployment.file.zenoh) as observer:
        try:
            launch.start()
            assert launch.clock is not None
            final, result.ended, result.failure = _drive(
                launch, observer, result.kills, scenario, give_up_s, started, limit_s
            )
        except Exception as exc:  # a launch that failed is the run's failure, with the peers' output
            result.failure = f"{type(exc).__name__}: {exc}"
        finally:
            result.wall_s = time.monotonic() - started
            clock = launch.clock
            launch.close()
            result.logs = {p.name: list(p.output) for p in launch.peers}
        if clock is None:
            return result
        result.mission_s = clock.now()
        seen = observer.seen(clock)
        result.undecodable = list(observer.undecodable)
    requests = [msgspec.json.encode(s.message.request) for s in seen if isinstance(s.message, Submit)]
    result.submissions, result.repeated = len(requests), len(requests) - len(set(requests))
    result.explained, result.missing = unheard(
        scenario, set(requests), result.kills, result.logs.get("world", []), result.mission_s
    )
    result.verdict = check(seen, final)
    result.recordings = _recordings(deployment, launch.robot)
    return result


def _recordings(deployment: Deployment, robot: str) -> list[str]:
    """Each recording of the run read back: a recorder killed leaves a cut file, readable
    up to its last complete chunk, and its successor starts a new one."""
    from opportune.components.recorder.bounds import recordings_in
    from opportune.components.replay.reading import RecordingError, read_recording

    recorder = next((p for p in deployment.file.peers if p.kind == "recorder"), None)
    if recorder is None or recorder.config.get("file"):
        return []
    folder = Path(str(recorder.config.get("folder", "recordings")))
    lines = []
    for files in recordings_in(folder.glob(f"*-{robot}-*.mcap")).values():  # a split one read once, whole
        path = files[0]
        try:
            rec = read_recording(path)
        except RecordingError as exc:
            lines.append(f"{path.name}: unreadable: {exc}")
            continue
        cut = "" if rec.complete else " (cut: read up to its last complete chunk)"
        several = f" in {len(rec.files)} files" if len(rec.files) > 1 else ""
        lines.append(f"{path.name}: {len(rec.messages)} messages{several}{cut}")
    return lines


def _drive(
    launch: Launch,
    observer: Observer,
    kills: list[Kill],
    scenario: Scenario,
    give_up_s: float,
    started: float,
    limit_s: float,
) -> tuple[Snapshot | None, str, str | None]:
    """Kill on plan and wait for the end: (the final snapshot, how it ended, a failure)."""
    assert launch.clock is not None
    clock = launch.clock
    pending = list(kills)
    quiet_since: float | None = None
    next_poll = 0.0
    while True:
        failure = launch.check()
        if failure is not None:
            return observer.snapshot(timeout_s=2.0), "failed", failure
        now = clock.now()
        if pending and now >= pending[0].planned_s and not launch.restarts.pending():
            _kill(launch, observer, pending.pop(0))
        for k in kills:
            _measure(launch, k)
        over_s = time.monotonic() - started > limit_s or now > give_up_s
        if over_s:
            return observer.snapshot(), "time up", None
        if pending or now <= scenario.last_s or launch.restarts.pending() or time.monotonic() < next_poll:
            time.sleep(0.01)
            continue
        next_poll = time.monotonic() + POLL_S
        snap = observer.snapshot(timeout_s=2.0)
        if snap is not None and _quiet(snap):
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since >= SETTLE_S:
                for k in kills:
                    _measure(launch, k)
                return observer.snapshot(), "quiet", None
        else:
            quiet_since = None


def _quiet(snap: Snapshot) -> bool:
    """Every task over and the robot idle."""
    idle = snap.state is not None and snap.state.running is None
    return idle and all(p.state in TERMINAL for p in snap.pool.tasks)


def _kill(launch: Launch, observer: Observer, kill: Kill) -> None:
    assert launch.clock is not None
    victim = next(p for p in launch.peers if p.name == kill.peer)
    state = observer.robot_state()
    kill.running = state.running.subtask_id if state is not None and state.running else None
    kill.pid = victim.process.pid
    kill.wall = time.time()
    kill.at_s = launch.clock.now(kill.wall)
    os.kill(victim.process.pid, signal.SIGKILL)


def _measure(launch: Launch, kill: Kill) -> None:
    """Fill in the launcher's times for ``kill`` once it has them."""
    if kill.wall is None or kill.back_after_s is not None:
        return
    for r in launch.restarts.history:
        if r.peer == kill.peer and r.detected_at >= kill.wall - 0.01:
            kill.detected_after_s = r.detected_at - kill.wall
            kill.cause = r.cause
            if r.ready_at is not None and not math.isnan(r.ready_at):
                kill.back_after_s = r.ready_at - kill.wall
            return


def report(result: RunResult, say: Callable[[str], None] = print, logs: bool = False) -> None:
    """The run's lines: the kills, how it ended, each check, each finding."""
    say(f"run {result.number} (seed {result.seed}): kills {', '.join(result.victims) or 'none'}")
    for k in result.kills:
        say(f"  kill {k.describe()}")
    say(
        f"  ended {result.ended or 'early'} at {result.mission_s:.0f} s mission after {result.wall_s:.1f} s; "
        f"{result.submissions} submissions seen (the scenario has {result.scenario_requests})"
        + (f", {result.repeated} of them the same request again" if result.repeated else "")
    )
    for text in result.explained:
        say(f"  not submitted, explained: {text}")
    for text in result.missing:
        say(f"  FAILED submitted: {text}")
    if result.failure:
        say(f"  FAILED: {result.failure}")
    if result.verdict is not None:
        say(f"  checks: {result.verdict.summary()}")
        for finding in result.verdict.findings:
            say(f"    {finding}")
    for text in result.recordings:
        say(f"  recording {text}")
    for text in result.undecodable:
        say(f"  undecodable: {text}")
    if logs or not result.ok:
        for name, lines in result.logs.items():
            say(f"  ----- {name}: its last {min(len(lines), 40)} lines -----")
            for line in lines[-40:]:
                say(f"    {line}")
