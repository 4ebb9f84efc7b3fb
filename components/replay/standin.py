"""``opportune replay FILE --replace PEER``: the recording stands in for one peer.

The recorded deployment (or ``--deployment``) is launched without PEER; the
launcher's own session holds PEER's liveliness token from before the first
peer starts (so the others see it alive as they would the real one), and
publishes what PEER published, each message at its recorded mission time on
the live mission clock.  The live recorder records the run, so its decisions
can be set beside the recorded ones (``opportune inspect``, ``plot``, a test).
When the recording is played out, the live run goes on to the recording's
last mission time and ``--linger`` seconds more, then stops.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

import msgspec

from opportune.components.errors import InputError
from opportune.components.launcher.deployment import Deployment, PeerSpec, find_deployment
from opportune.components.launcher.launch import Launch, LaunchError
from opportune.components.runtime.clock import format_mission
from opportune.components.runtime.datadir import data_dir
from opportune.schemas import topics
from opportune.schemas.common import Error

from .play import mission_log0, play, select, stand_in_publisher, wait_until
from .reading import Recording

EXIT_OK, EXIT_FAILED = 0, 1


class StandInLaunch(Launch):
    """A launch whose own session also holds the replaced peer's token, from before
    any peer runs, as if the replaced peer had started first."""

    def __init__(self, deployment: Deployment, stand_in: str, **kwargs: Any) -> None:
        super().__init__(deployment, stand_ins=(stand_in,), **kwargs)
        self.stand_in = stand_in


class CommandGate:
    """A recorded robot does not react to commands, so a recorded state that
    shows a subtask running is held until the live task layer has commanded
    that subtask (at most ``timeout_s``): a live decision taken a few
    milliseconds later than the recorded one then meets the recording instead
    of racing it (at 300x, a tick of the task layer is 15 mission seconds)."""

    def __init__(self, session: Any, key: str, timeout_s: float = 2.0) -> None:
        self.commanded: set[str] = set()
        self.changed = threading.Condition()
        self.timeout_s = timeout_s
        self.held_s = 0.0
        self.subscriber = session.declare_subscriber(key, self._on_command)

    def _on_command(self, sample: Any) -> None:  # a Zenoh callback: a small decode, no waiting
        try:
            command = json.loads(sample.payload.to_bytes())
        except ValueError:
            return
        if isinstance(command, dict) and command.get("type") == "start":
            with self.changed:
                self.commanded.add(str(command.get("subtask", {}).get("id")))
                self.changed.notify_all()

    def hold(self, m: Any) -> float:
        if not m.topic.endswith("/data/state"):
            return 0.0
        running = (json.loads(m.data).get("running") or {}).get("subtask_id")
        if not running:
            return 0.0
        t0 = time.monotonic()
        with self.changed:
            self.changed.wait_for(lambda: running in self.commanded, timeout=self.timeout_s)
        held = time.monotonic() - t0
        self.held_s += held
        return held


def deployment_of(recording: Recording, reference: str | None) -> Deployment:
    """``--deployment``, else the recorded file, else the built-in of the same name."""
    if reference:
        return find_deployment(reference)
    recorded = recording.deployment
    if not recorded:
        raise InputError(
            Error(
                code="no_deployment",
                detail="the recording names no deployment; give --deployment",
                where=str(recording.path),
            )
        )
    if Path(recorded).is_file():
        return find_deployment(recorded)
    return find_deployment(Path(recorded).stem)


def without(deployment: Deployment, peer: str, record_to: Path | None) -> Deployment:
    names = [p.name for p in deployment.file.peers]
    if peer not in names:
        raise InputError(
            Error(
                code="unknown_peer",
                detail=f"the deployment has no peer {peer!r} (it has {', '.join(names)})",
                where="--replace",
            )
        )
    peers = []
    for p in deployment.file.peers:
        if p.name == peer:
            continue
        if p.kind == "recorder" and record_to is not None:
            p = PeerSpec(name=p.name, kind=p.kind, config={**p.config, "file": str(record_to)})
        peers.append(p)
    return msgspec.structs.replace(deployment, file=msgspec.structs.replace(deployment.file, peers=peers))


def stand_in(recording: Recording, args: argparse.Namespace, keys: list[str], stop: threading.Event) -> int:
    peer: str = args.replace
    deployment = without(deployment_of(recording, args.deployment), peer, args.record)
    robot = args.robot or recording.robot or deployment.robot
    messages = select(recording, keys, robot=robot, replace=peer)
    log0 = mission_log0(recording)
    clock = recording.clock()
    assert clock is not None  # mission_log0 checked it
    speed = clock[1] * args.speed
    launch = StandInLaunch(
        deployment,
        peer,
        speed=speed,
        port=0,
        robot=robot,
        echo=print if args.logs else None,
        connect=list(args.connect or []),  # the live run joins whatever listens there
        data=data_dir(),  # its recording and journal in the data folder, as under opportune up
    )
    print(
        f"standing in for {peer} of {deployment.source} (robot {robot}, clock x{speed:g}) with {len(messages)} recorded messages",
        flush=True,
    )
    try:
        launch.start(stop)  # a Ctrl-C ends the wait for the live peers, and a second one hurries their stop
    except LaunchError as exc:
        print(f"error: launch failed: {exc}", file=sys.stderr)
        launch.close()
        return EXIT_FAILED
    assert launch.clock is not None and launch.session is not None
    print(f"started {', '.join(p.name for p in launch.peers)}; {peer} is the recording", flush=True)
    failure: list[str] = []

    def halted() -> bool:
        if stop.is_set() or failure:
            return True
        for p in launch.peers:  # a live peer that died ends the replay: its run proves nothing
            code = p.process.poll()
            if code is not None:
                failure.append(f"peer {p.name} exited with code {code}")
        return bool(failure)

    shown = {"next": 0.0}

    def progress(n: int, _m: Any) -> None:  # a line a second: where the mission is
        assert launch.clock is not None  # replaying: the mission runs
        if time.monotonic() >= shown["next"] or n == len(messages):
            shown["next"] = time.monotonic() + 1.0
            print(
                f"  mission {format_mission(launch.clock.now())}: {n}/{len(messages)} messages as {peer}",
                flush=True,
            )

    # recorded mission time -> the live clock: wall0 is the live epoch, speed the ratio of the clocks
    gate = CommandGate(launch.session, launch.keys.of(topics.COMMAND)) if peer == "subtask" else None
    sent = play(
        messages,
        stand_in_publisher(launch.session, peer),
        log0_ns=log0,
        wall0=launch.clock.epoch,
        speed=args.speed,
        stop=halted,
        progress=progress,
        hold=gate.hold if gate is not None else None,
    )
    if gate is not None:
        gate.subscriber.undeclare()
    end_ns = recording.messages[-1].log_time_ns if recording.messages else log0
    if not failure and not stop.is_set():
        # to the recorded end, and a little more: what the last replayed message
        # caused (a task done) takes the live peers a few milliseconds
        held = gate.held_s if gate is not None else 0.0
        wait_until(launch.clock.epoch + (end_ns - log0) / 1e9 / args.speed + held + args.linger, halted)
    codes = launch.close()
    print(f"published {sent} of {len(messages)} recorded messages as {peer}")
    bad = {n: c for n, c in codes.items() if c != 0}
    for f in failure:
        print(f"error: {f}", file=sys.stderr)
    if bad:
        print("stopped, but " + ", ".join(f"{n} exited {c}" for n, c in bad.items()), file=sys.stderr)
    return EXIT_FAILED if failure or bad or sent < len(messages) else EXIT_OK
