"""Recording and replay with real peers as processes on loopback.

A short scenario is recorded once per module (its own robot namespace and
ports); the file is read back with the official ``mcap`` reader and every
message validated against its channel's JSON Schema; ``opportune replay
--replace subtask`` stands in for the robot while the other peers run live and
makes the same decisions; a plain replay reaches a Zenoh subscriber at its
pace; a recorder killed mid-run leaves a readable file; and the recorder peer
takes a burst without loss.  Readiness is always a liveliness token.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import jsonschema
import msgspec
import pytest
import zenoh
from mcap.reader import make_reader

from opportune.components.launcher.deployment import Deployment, PeerSpec, load_deployment
from opportune.components.launcher.launch import Launch, free_port
from opportune.components.replay.play import select
from opportune.components.replay.reading import read_recording
from opportune.components.runtime.session import open_session, wait_alive
from opportune.components.runtime.signals import SAME_PRESS_S
from opportune.schemas import topics
from opportune.schemas.codec import decode, encode
from opportune.schemas.commands import StartSubtask, SubtaskCommand
from opportune.schemas.status import TaskStatus
from tests.conftest import ROOT, until
from tests.integration.programs import Program

pytestmark = pytest.mark.slow  # every test here starts processes

OPPORTUNE = [sys.executable, "-m", "opportune.components.cli"]
FIXTURE = ROOT / "tests" / "fixtures" / "recording.toml"
TERMINAL = {"done", "cancelled", "rejected"}


def recording_to(deployment: Deployment, path: Path, keep: set[str] | None = None) -> Deployment:
    peers = []
    for p in deployment.file.peers:
        if keep is not None and p.name not in keep:
            continue
        if p.kind == "recorder":
            p = PeerSpec(name=p.name, kind=p.kind, config={**p.config, "file": str(path)})
        peers.append(p)
    return msgspec.structs.replace(deployment, file=msgspec.structs.replace(deployment.file, peers=peers))


def run_to_the_end(launch: Launch, tasks: int, timeout_s: float = 40.0) -> dict[str, TaskStatus]:
    """Follow the statuses until ``tasks`` tasks have ended."""
    assert launch.session is not None
    last: dict[str, TaskStatus] = {}
    lock = threading.Lock()

    def on_status(sample: zenoh.Sample) -> None:
        s = decode(sample.payload.to_bytes(), TaskStatus)
        with lock:
            last[s.task_id] = s

    sub = launch.session.declare_subscriber(launch.keys.of(topics.STATUS), on_status)

    def over() -> bool:
        with lock:
            return len(last) >= tasks and all(s.state in TERMINAL for s in last.values())

    until("the run to end", over, timeout_s, failed=launch.check, seen=lambda: last)
    sub.undeclare()
    return dict(last)


def show(launch: Launch, codes: dict[str, int]) -> None:
    for peer in launch.peers:
        print(f"----- {peer.name} (exit {codes.get(peer.name)}) -----")
        print("\n".join(peer.output))


def started(path: Path) -> list[str]:
    out = []
    for m in read_recording(path).on("data/command"):
        cmd = decode(m.data, SubtaskCommand)
        if isinstance(cmd, StartSubtask):
            out.append(cmd.subtask.id)
    return out


def outcomes(path: Path) -> dict[str, str]:
    last: dict[str, str] = {}
    for m in read_recording(path).messages:
        if "/data/status/" in m.topic:
            s = decode(m.data, TaskStatus)
            last[s.task_id] = s.state
    return last


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, dict[str, TaskStatus]]]:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    launch = Launch(recording_to(load_deployment(FIXTURE), path), robot="it-recorded", port=0, echo=None)
    codes: dict[str, int] = {}
    try:
        launch.start()
        final = run_to_the_end(launch, tasks=2)
    finally:
        codes = launch.close()
        show(launch, codes)
    assert codes == dict.fromkeys(codes, 0), codes
    yield path, final


def test_a_real_run_reads_back_with_the_official_reader_and_fits_its_schemas(recorded):
    path, final = recorded
    assert {s.state for s in final.values()} == {"done"}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "a cleanly stopped recording has its summary"
        topics = {c.topic for c in summary.channels.values()}
        base = "opportune/it-recorded"
        for key in (
            "data/state",
            "data/schedule",
            "data/pool",
            "data/command",
            "data/world",
            "data/solve/request",
            "data/solve/reply",
        ):
            assert f"{base}/{key}" in topics, key
        assert {f"{base}/alive/{p}" for p in ("scheduler", "task", "subtask", "user", "world")} <= topics
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["opportune"]["deployment"] == str(FIXTURE)
        assert meta["opportune"]["opportune_version"]
        assert float(meta["clock"]["speed"]) == 300
        assert meta["recording"]["failed"] == "0"
        n = 0
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            assert schema is not None and schema.encoding == "jsonschema", channel.topic
            assert channel.message_encoding == "json"
            jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            n += 1
        assert summary.statistics is not None
        assert n == summary.statistics.message_count == int(meta["recording"]["written"])


@pytest.mark.parametrize("peer", ["subtask", "world"])
def test_replace_a_peer_with_its_recording_and_get_the_same_decisions(recorded, tmp_path, peer):
    """The robot (its states) or the world (its changes, and its requests asked again)."""
    path, _ = recorded
    replayed = tmp_path / "replayed.mcap"
    r = subprocess.run(
        [*OPPORTUNE, "replay", str(path), "--replace", peer, "--deployment", str(FIXTURE),
         "--robot", f"it-replaced-{peer}", "--record", str(replayed)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    print(r.stdout, r.stderr)
    assert r.returncode == 0
    assert f"{peer} is the recording" in r.stdout
    # The live task layer commanded the same subtasks, in the same order, and
    # every task ended as it did: it could not tell the recording from the peer.
    assert started(replayed) == started(path) and started(path)
    assert outcomes(replayed) == outcomes(path)
    rec = read_recording(replayed)
    assert f"opportune/it-replaced-{peer}/alive/{peer}" in rec.channels  # the recording held the peer's token


def _peer_pid(robot: str, module: str) -> int | None:
    """The process of ``module`` started for ``robot`` (its config names the robot), if any."""
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                argv = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if module.encode() in argv and any(f'"robot":"{robot}"'.encode() in a for a in argv):
                return int(entry.name)
    return None


def test_ctrl_c_twice_during_a_stand_in_kills_the_live_peer_that_does_not_stop(recorded):
    """replay --replace's start is given the stop flag, so a second Ctrl-C hurries its stop."""
    path, _ = recorded
    robot = f"it-twice-{os.getpid()}"
    replay = Program("opportune replay", [*OPPORTUNE, "replay", str(path), "--replace", "subtask", "--deployment",
                                          str(FIXTURE), "--robot", robot, "--speed", "0.05"])  # fmt: skip
    try:
        replay.wait_for("subtask is the recording", timeout_s=60)
        task = _peer_pid(robot, "opportune.components.task.peer")
        assert task is not None, replay.text
        os.kill(task, signal.SIGSTOP)  # a live peer that cannot see its SIGTERM
        replay.process.send_signal(signal.SIGINT)
        time.sleep(SAME_PRESS_S + 0.3)  # a second press, not the first passed on twice
        replay.process.send_signal(signal.SIGINT)
        replay.process.wait(timeout=20)
        replay.reader.join(timeout=5)
        assert re.search(r"asked to stop again: killing [a-z, ]*\btask\b[a-z, ]* without waiting", replay.text), \
            replay.text  # fmt: skip
        assert "did not stop within" not in replay.text, replay.text
        until("the task layer gone", lambda: not os.path.exists(f"/proc/{task}"), 10)
    finally:
        replay.stop(signal.SIGTERM, 20)


def test_a_plain_replay_reaches_a_subscriber_at_its_pace(recorded):
    path, _ = recorded
    port = free_port()
    got: list[tuple[str, float]] = []
    expected = select(read_recording(path), ["data/state", "data/status/*"], robot="it-plain")
    with open_session("peer", listen=[f"tcp/127.0.0.1:{port}"]) as session:
        sub = session.declare_subscriber(
            "opportune/it-plain/data/**", lambda s: got.append((str(s.key_expr), time.time()))
        )
        token = session.liveliness().declare_token("opportune/it-plain/alive/listener")
        r = subprocess.run(
            [*OPPORTUNE, "replay", str(path), "--keys", "data/state,data/status/*", "--robot", "it-plain",
             "--speed", "4", "--connect", f"tcp/127.0.0.1:{port}", "--listen", "tcp/127.0.0.1:0",
             "--wait-alive", "opportune/it-plain/alive/listener"],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        print(r.stdout, r.stderr)
        token.undeclare()
        sub.undeclare()
    assert r.returncode == 0
    assert [k for k, _ in got] == [m.topic for m in expected]
    span = (expected[-1].log_time_ns - expected[0].log_time_ns) / 1e9 / 4
    assert got[-1][1] - got[0][1] == pytest.approx(span, abs=0.25)


def test_a_recorder_killed_mid_run_leaves_a_file_readable_to_its_last_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    launch = Launch(recording_to(load_deployment(FIXTURE), path), robot="it-killed", port=0, echo=None)
    try:
        launch.start()
        recorder = next(p for p in launch.peers if p.name == "recorder")
        assert launch.session is not None
        statuses = threading.Event()
        sub = launch.session.declare_subscriber(launch.keys.of(topics.STATUS), lambda _s: statuses.set())
        assert statuses.wait(20), "no status published"
        # a little more than one flush period of traffic, measured by what the recorder flushed
        until("a flushed chunk or two", lambda: path.stat().st_size >= 4096, 10, give_up=True)  # killed anyway
        os.killpg(recorder.process.pid, signal.SIGKILL)
        recorder.process.wait()
        sub.undeclare()
    finally:
        codes = launch.close()
        show(launch, codes)
    rec = read_recording(path)
    assert not rec.complete
    assert rec.metadata["opportune"]["robot"] == "it-killed"
    assert any(m.topic.endswith("/data/state") for m in rec.messages)
    assert subprocess.run([*OPPORTUNE, "inspect", str(path)], capture_output=True, timeout=30).returncode == 0


def test_the_recorder_peer_takes_a_burst_without_loss(tmp_path):
    path = tmp_path / "burst.mcap"
    deployment = recording_to(load_deployment(FIXTURE), path, keep={"recorder"})
    n = 20_000
    launch = Launch(deployment, robot="it-burst", port=0, echo=None)
    try:
        launch.start()
        with open_session("peer", listen=["tcp/127.0.0.1:0"], connect=[launch.endpoint]) as session:
            assert wait_alive(session, "opportune/it-burst/alive/recorder", 10)
            # a real wire type, so the recorder checks each one against its schema as it writes it
            pub = session.declare_publisher(
                "opportune/it-burst/data/status/t1-GoTo",
                encoding=zenoh.Encoding("application/json").with_schema("opportune.TaskStatus"),
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            payload = encode(TaskStatus(task_id="t1-GoTo", state="scheduled", t_s=1, reason="x" * 130))
            for _ in range(n):
                pub.put(payload)
            # the last one on a key of its own: when it is recorded, every one before it is too
            session.put(
                "opportune/it-burst/data/status/end", encode(TaskStatus(task_id="end", state="done", t_s=2)),
                congestion_control=zenoh.CongestionControl.BLOCK,
            )  # fmt: skip
            pub.undeclare()
            # stop only once the file shows the marker (a file being written reads up to its last flush)
            until("the marker in the file", lambda: read_recording(path).on("data/status/end"), 20, every_s=0.1,
                  give_up=True)  # judged below, with the count  # fmt: skip
    finally:
        codes = launch.close()
        show(launch, codes)
    assert codes == {"recorder": 0}
    rec = read_recording(path)
    assert rec.complete
    assert len(rec.on("data/status/t1-GoTo")) == n
    assert not rec.on("data/refused")  # every one fitted its schema
