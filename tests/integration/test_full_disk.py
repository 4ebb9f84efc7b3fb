"""The task layer on a filesystem that fills up and empties again (issue 14).

A whole deployment (``opportune up``, every peer its own process) runs in a
private mount namespace in which the task layer's journal lives on a small
tmpfs; the test fills that tmpfs to the last byte from inside the namespace
(``nsenter``), submits and cancels through the user layer, frees the space,
submits again, and then checks every reply against the statuses published
and the task layer's pool:

- while the disk is full every change is refused with ``storage_unavailable``
  (or accepted, if the save did reach the disk: then it must stay accepted);
- a refused task is in no pool and never shows any status but ``rejected``;
  a refused cancel leaves its task as it was;
- once there is room the layer takes tasks again, by itself;
- the task layer's log says so once (no traceback, no line per request).

Needs root (``unshare -m`` and ``mount -t tmpfs``): skipped, saying why, where
that is not possible.  It prints its figures (``pytest -n 0 -s`` shows them: the test in this
process, not on a worker).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import msgspec
import pytest
import zenoh

from opportune.components.launcher.client import Client
from opportune.schemas import topics
from opportune.schemas.codec import decode
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Accepted, Rejected
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import TaskRequest
from tests.conftest import ROOT, until

pytestmark = pytest.mark.slow  # every test here starts processes

LAYERS = ROOT / "tests" / "fixtures" / "layers.toml"
NOTE = TaskRequest(type="DeliverMessage", owner="Carol", latest_end_s=40_000, priority=2, params={"person": "Bob"})
TMPFS = "2m"
FULL_REQUESTS = 20


def why_not() -> str | None:
    """Why a private tmpfs cannot be mounted here (None: it can)."""
    for tool in ("unshare", "nsenter", "mount"):
        if shutil.which(tool) is None:
            return f"needs the {tool} command (util-linux)"
    if os.geteuid() != 0:
        return "needs root to mount a tmpfs in a private mount namespace (unshare -m)"
    probe = subprocess.run(
        ["unshare", "-m", "--propagation", "private", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
        capture_output=True, text=True, timeout=20,
    )  # fmt: skip
    if probe.returncode != 0:
        return f"cannot mount a tmpfs in a private mount namespace: {probe.stderr.strip()}"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Namespace:
    """``opportune up`` inside a private mount namespace with a tmpfs at ``mount``."""

    def __init__(self, deployment: Path, mount: Path, port: int, robot: str, log: Path) -> None:
        self.mount, self.log = mount, log
        script = f'mount -t tmpfs -o size={TMPFS} tmpfs "{mount}" && exec "$@"'
        command = [sys.executable, "-m", "opportune.components.cli", "up", str(deployment)]
        self.process = subprocess.Popen(
            ["unshare", "-m", "--propagation", "private", "sh", "-c", script, "sh", *command,
             "--port", str(port), "--robot", robot],
            stdout=log.open("w"), stderr=subprocess.STDOUT, cwd=ROOT,
        )  # fmt: skip

    def inside(self, shell: str) -> subprocess.CompletedProcess[str]:
        """Run ``shell`` in the deployment's mount namespace."""
        return subprocess.run(
            ["nsenter", "-t", str(self.process.pid), "-m", "sh", "-c", shell],
            capture_output=True, text=True, timeout=30,
        )  # fmt: skip

    def fill(self) -> str:
        self.inside(f'cat /dev/zero > "{self.mount}/fill"')  # stops at "No space left on device"
        return self.inside(f'df -k "{self.mount}" | tail -1').stdout.strip()

    def free(self) -> str:
        self.inside(f'rm -f "{self.mount}/fill"')
        return self.inside(f'df -k "{self.mount}" | tail -1').stdout.strip()

    def stop(self) -> str:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.log.read_text(errors="replace")


@pytest.fixture
def full_disk(tmp_path):
    reason = why_not()
    if reason:
        pytest.skip(reason)
    mount = tmp_path / "journal"
    mount.mkdir()
    text = LAYERS.read_text().replace(
        "config = { options", f'config = {{ journal = "{mount}/task.sqlite", options'
    )
    deployment = tmp_path / "full-disk.toml"
    deployment.write_text(text)
    port, robot = _free_port(), f"fulldisk-{os.getpid()}"
    ns = Namespace(deployment, mount, port, robot, tmp_path / "up.log")
    try:
        with Client(robot, [f"tcp/127.0.0.1:{port}"], timeout_s=60) as client:
            assert client.wait_for("user") and client.wait_for("task"), ns.log.read_text()
            client.timeout_s = 10
            yield ns, client
    finally:
        output = ns.stop()
        print("----- opportune up -----")
        print(output)


def test_a_full_disk_refuses_changes_takes_nothing_back_and_recovers(full_disk):
    ns, client = full_disk
    assert client.session is not None
    statuses: list[TaskStatus] = []
    lock = threading.Lock()

    def on_status(sample: zenoh.Sample) -> None:
        with lock:
            statuses.append(decode(sample.payload.to_bytes(), TaskStatus))

    sub = client.session.declare_subscriber(client.keys.of(topics.STATUS), on_status)

    def now() -> int:
        snap = client.snapshot()
        assert isinstance(snap, Snapshot), snap
        return snap.pool.t_s

    def submit(owner: str) -> tuple[str | None, Accepted | Rejected]:
        t = now()
        reply = client.submit(msgspec.structs.replace(NOTE, owner=owner, earliest_start_s=t, latest_end_s=t + 40_000))
        assert isinstance(reply, Accepted | Rejected), reply
        return (reply.task_id if isinstance(reply, Accepted) else None), reply

    replies: list[tuple[str, Accepted | Rejected]] = []  # (phase, reply)
    before = [submit(f"Before{k}") for k in range(3)]
    assert all(isinstance(r, Accepted) for _, r in before), before
    first = before[0][0]
    assert first is not None  # accepted: it has an id
    replies += [("before", r) for _, r in before]

    print(f"filled: {ns.fill()}")
    full = [submit(f"Full{k}") for k in range(FULL_REQUESTS)]
    replies += [("full", r) for _, r in full]
    cancel = client.cancel(first, "while the disk is full")
    refused_cancel = isinstance(cancel, Rejected)
    if refused_cancel:
        assert [e.code for e in cancel.errors] == ["storage_unavailable"], cancel

    print(f"freed: {ns.free()}")
    after = [submit(f"After{k}") for k in range(5)]
    replies += [("after", r) for _, r in after]

    accepted = {r.task_id for _, r in replies if isinstance(r, Accepted)}
    refused = [r for _, r in full if isinstance(r, Rejected)]
    codes = {e.code for r in refused for e in r.errors}
    def states() -> dict[str, str]:
        snap = client.snapshot()
        assert isinstance(snap, Snapshot), snap
        return {p.task.id: p.state for p in snap.pool.tasks}

    def scheduled() -> dict[str, str] | None:  # every accepted task gets its "scheduled" once the scheduler has answered
        pool = states()
        return pool if all(pool.get(t) not in (None, "accepted") for t in accepted) else None

    pool = until("every accepted task past 'accepted'", scheduled, 30, every_s=0.2, give_up=True) or states()
    sub.undeclare()

    with lock:
        seen = list(statuses)
    rejected_ids = {s.task_id for s in seen if s.state == "rejected"}
    contradictions = [
        s for s in seen
        if (s.task_id in accepted and s.state == "rejected")
        or (s.task_id in rejected_ids and s.state != "rejected")
    ]  # fmt: skip
    lost = sorted(t for t in accepted if t not in pool)
    refused_in_pool = sorted(t for t in rejected_ids if t in pool)
    print(
        f"requests answered: {len(replies) + 1} (3 before, {FULL_REQUESTS} and a cancel while full, 5 after); "
        f"while full: {len(refused)} rejected ({', '.join(sorted(codes)) or '-'}), "
        f"{FULL_REQUESTS - len(refused)} accepted, the cancel {'rejected' if refused_cancel else 'accepted'}; "
        f"after space returned: {sum(isinstance(r, Accepted) for _, r in after)} of 5 accepted; "
        f"tasks whose status contradicts a reply: {len(contradictions)}; accepted tasks not in the pool: "
        f"{len(lost)}; refused tasks in the pool: {len(refused_in_pool)}"
    )
    assert len(refused) >= FULL_REQUESTS // 2, "the filled disk refused almost nothing: was it full?"
    assert codes == {"storage_unavailable"}, codes
    assert all(isinstance(r, Accepted) for _, r in after), after
    assert contradictions == [] and lost == [] and refused_in_pool == []
    if refused_cancel:
        assert pool[first] != "cancelled"
    assert all(pool[t] != "accepted" for t in accepted), pool  # scheduled (or further): it went on
    log = ns.stop()
    task_lines = [line for line in log.splitlines() if line.lstrip().startswith("task |")]
    assert not any("Traceback" in line for line in task_lines), "\n".join(task_lines)
    said = [line for line in task_lines if "cannot save the journal" in line or "journal still not" in line]
    assert len(said) <= 3, said  # once, then once per interval: not once per request
    assert any("saved again" in line for line in task_lines)
