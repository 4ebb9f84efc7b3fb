"""The layers as real Zenoh peers: tasks in through the user layer, statuses out."""

from __future__ import annotations

import re

import pytest
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.verify.validator import validate
from opportune.schemas import topics
from opportune.schemas.codec import decode, encode
from opportune.schemas.common import Error
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Accepted, Rejected, UserReply
from opportune.schemas.state import RobotState
from opportune.schemas.task import TaskRequest

pytestmark = pytest.mark.slow  # every test here starts processes

COFFEE = TaskRequest(
    type="DeliverDrink", owner="Alice", latest_end_s=900, priority=10, params={"person": "Alice"}
)
NOTE = TaskRequest(
    type="DeliverMessage", owner="Carol", latest_end_s=2400, priority=2, params={"person": "Bob"}
)
MAIL = TaskRequest(type="Transport", owner="Dave", latest_end_s=3600, priority=3,
                   params={"object": "Mail", "from": "MailRoom", "to": "Office201"})  # fmt: skip
LIFE = ["accepted", "scheduled", "running", "done"]


def test_every_task_is_scheduled_and_done_in_a_valid_order(layers):
    ids = []
    for request in (COFFEE, NOTE, MAIL):
        reply = layers.submit(request)
        assert isinstance(reply, Accepted), reply
        ids.append(reply.task_id)
    layers.until(
        "every task done", lambda: all(getattr(layers.last(t), "state", None) == "done" for t in ids)
    )
    for t in ids:
        states = list(dict.fromkeys(s.state for s in layers.of(t)))
        assert states == LIFE, f"{t}: {states}"
        scheduled = next(s for s in layers.of(t) if s.state == "scheduled")
        assert scheduled.expected_start_s is not None and scheduled.expected_end_s is not None
    snap = layers.client.snapshot()
    assert isinstance(snap, Snapshot)
    executed = snap.pool.executed
    assert len(executed) == 5 and snap.schedule.entries == []
    subtasks = [s for p in snap.pool.tasks for s in p.task.subtasks]
    # the executed chain, with its real times, obeys every constraint of the model
    assert (
        validate(subtasks, find_map("office"), RobotState(location="Home"), executed[0].start_s, executed)
        == []
    )
    coffee = next(p for p in snap.pool.tasks if p.task.id == ids[0])
    assert coffee.expected_end_s is not None, coffee
    assert coffee.expected_end_s <= coffee.task.request.latest_end_s  # the coffee arrived hot, in its window


def test_a_rejected_request_gets_its_reason(layers):
    reply = layers.submit(
        TaskRequest(type="DeliverDrink", owner="Zed", latest_end_s=900, params={"person": "Zed"})
    )
    assert isinstance(reply, Rejected)
    assert reply.errors[0].code == "unknown_person" and reply.errors[0].where == "request.params.to"
    # the reply names the status it was published under: the client can tell which is its own
    assert reply.task_id is not None
    layers.until("the rejected status", lambda: getattr(layers.last(reply.task_id), "state", None) == "rejected")
    assert "Zed" in layers.last(reply.task_id).reason
    # a payload that is not a request at all is answered too, with the place of the fault
    session: zenoh.Session = layers.launch.session
    replies = list(
        session.get(
            layers.launch.keys.of(topics.USER_SERVICE),
            payload=b'{"type": "submit", "request": {"type": 5}}',
            timeout=5,
        )
    )
    assert replies[0].ok is not None, replies[0].err
    answer = decode(replies[0].ok.payload.to_bytes(), UserReply)
    assert isinstance(answer, Rejected) and answer.errors[0].where == "$.request.type"
    assert answer.task_id is None  # it had no id: no status was published for it
    snap = layers.client.snapshot()
    assert snap.pool.tasks == []  # nothing half-accepted


def test_cancelling_a_task_removes_it_from_the_schedule(layers):
    later = TaskRequest(
        type="GoTo", owner="Grace", earliest_start_s=3000, latest_end_s=9000, params={"room": "Lab"}
    )
    keep = layers.submit(later)
    drop = layers.submit(TaskRequest(type="GoTo", owner="Erin", earliest_start_s=3000, latest_end_s=9000, params={"room": "Kitchen"}))  # fmt: skip
    assert isinstance(keep, Accepted) and isinstance(drop, Accepted)
    layers.until(
        "both scheduled",
        lambda: all(getattr(layers.last(t.task_id), "state", None) == "scheduled" for t in (keep, drop)),
    )
    assert {e.task_id for e in layers.client.snapshot().schedule.entries} == {keep.task_id, drop.task_id}
    assert isinstance(layers.client.cancel(drop.task_id, "Erin went home"), Accepted)
    layers.until(
        "the cancelled status", lambda: getattr(layers.last(drop.task_id), "state", None) == "cancelled"
    )
    assert layers.last(drop.task_id).reason == "Erin went home"
    snap = layers.client.snapshot()
    assert {e.task_id for e in snap.schedule.entries} == {keep.task_id}
    again = layers.client.cancel(drop.task_id)
    assert isinstance(again, Rejected) and again.errors[0].code == "task_over"


def test_the_scheduler_answers_a_bad_payload_with_an_error(layers):
    session: zenoh.Session = layers.launch.session
    replies = list(session.get(layers.launch.keys.of(topics.SOLVE_SERVICE), payload=b"{not json", timeout=5))
    assert len(replies) == 1 and replies[0].err is not None
    error = decode(replies[0].err.payload.to_bytes(), Error)
    assert error.code == "malformed_json"
    bad_field = encode({"map": {}, "subtasks": [], "state": {}, "now_s": -1})
    refused = list(session.get(layers.launch.keys.of(topics.SOLVE_SERVICE), payload=bad_field, timeout=5))[0]
    assert refused.err is not None, refused.ok
    error = decode(refused.err.payload.to_bytes(), Error)
    assert error.code == "invalid_field" and error.where.startswith("$.")


def test_the_documented_plain_zenoh_client_works(layers, tmp_path):
    """docs/architecture.md's example, pointed at this test's deployment."""
    import re
    import subprocess
    import sys

    from tests.conftest import ROOT

    doc = (ROOT / "docs" / "architecture.md").read_text()
    example = re.search(r"### Attaching by key expression.*?```python\n(.*?)```", doc, re.S)
    assert example is not None, "docs/architecture.md lost its example of attaching by key expression"
    code = example.group(1)
    code = code.replace("tcp/127.0.0.1:7460", layers.launch.endpoint).replace(
        "opportune/office/", f"opportune/{layers.launch.robot}/"
    )
    script = tmp_path / "client.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "{'type': 'accepted', 'task_id': 't1-DeliverDrink'}"
    # a status goes out again when a repair moves the task's expected times (the robot ran late
    # at this speed on a loaded machine): the states, each counted once, come in this order
    states = [line.split()[1] for line in lines[1:]]
    assert [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]] == ["accepted", "scheduled", "running", "done"], r.stdout  # fmt: skip


def test_the_client_commands_against_a_running_deployment(layers):
    import subprocess
    import sys

    where = ["--robot", layers.launch.robot, "--connect", layers.launch.endpoint]

    def opportune(*args: str) -> subprocess.CompletedProcess[str]:
        cmd = [sys.executable, "-m", "opportune.components.cli", *args, *where]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=60)

    r = opportune(
        "submit", "GoTo", "--owner", "Grace", "--param", "room=Lab", "--window", "+9000:+15000", "--no-wait"
    )
    # no state file (--connect): the launcher tells its day on srv/clock, so the window is in times of day
    assert r.returncode == 0 and re.match(r"accepted: t1-GoTo \(GoTo for Grace, window \d\d:\d\d-\d\d:\d\d \(mission ",
                                          r.stdout), (  # fmt: skip
        r.stdout + r.stderr
    )
    r = opportune("submit", "GoTo", "--owner", "Grace", "--param", "room=Mars", "--window", "+0:+900")
    assert r.returncode == 4 and "request.params.room: unknown location 'Mars'" in r.stderr  # refused
    r = opportune("status", "--json")
    snap = decode(r.stdout, Snapshot)
    assert [p.task.id for p in snap.pool.tasks] == ["t1-GoTo"] and snap.state is not None
    r = opportune("status")
    assert "t1-GoTo" in r.stdout and "GoTo for Grace" in r.stdout
    r = opportune("cancel", "t1-GoTo", "--reason", "not needed")
    assert r.returncode == 0 and r.stdout.strip() == "cancelled: t1-GoTo"
    layers.until(
        "the cancelled status", lambda: getattr(layers.last("t1-GoTo"), "state", None) == "cancelled"
    )
    r = opportune("cancel", "t1-GoTo", "--json")
    assert r.returncode == 4 and '"code":"task_over"' in r.stdout  # refused: exit 4 (components/exits.py)
