"""An upgrade: what Opportune 0.2.0 wrote is read by this version (issue 25, item 5).

The files in tests/fixtures/release-0.2.0/ were written by 0.2.0's own code (make.py there says
how, and at which commit); they are kept as made.  A journal a 0.2.0 task layer left is resumed
by this one, every task in its state, and the messages a 0.2.0 peer sends decode here."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import UnionType

import msgspec
import pytest

from opportune.components.domain.building import find_map
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.task.journal import Journal
from opportune.components.verify.validator import validate_reply
from opportune.schemas.clock import ClockStart
from opportune.schemas.codec import decode, encode
from opportune.schemas.pool import Snapshot, TaskPool
from opportune.schemas.requests import Accepted, Submit, UserReply, UserRequest
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import TaskRequest
from tests.unit.cores import OPTIONS

RELEASE = Path(__file__).resolve().parents[2] / "fixtures" / "release-0.2.0"
EXPECTED = json.loads((RELEASE / "expected.json").read_text())
KINDS: dict[str, type | UnionType] = {"Submit": UserRequest, "Accepted": UserReply, "TaskStatus": TaskStatus, "TaskPool": TaskPool,
         "Snapshot": Snapshot, "ClockStart": ClockStart}  # fmt: skip


def _copy(tmp_path: Path) -> Path:
    path = tmp_path / "task.sqlite"
    shutil.copy(RELEASE / "task.sqlite", path)
    return path


def test_a_journal_written_by_0_2_0_is_resumed_whole(tmp_path):
    journal = Journal(_copy(tmp_path), EXPECTED["epoch"])
    kept = journal.load()
    assert kept is not None and journal.archived is None  # this mission's: read, not moved aside
    layer = TaskLayer(find_map("office"), "r", OPTIONS)
    now = EXPECTED["now"]
    layer.restore(kept, now)
    states = {p.task.id: p.state for p in layer.task_pool(now).tasks}
    assert states == EXPECTED["tasks"]
    # what 0.2.0 had no field for reads as the field's default: no request id, no client
    assert all(h.task.request_id is None for h in layer.pool.kept.tasks.values())
    # the resumed layer goes on: it saves in this version's rows and reads them back
    assert journal.save(layer.saved()) >= 0
    again = Journal(journal.path, EXPECTED["epoch"]).load()
    assert again is not None and list(again.tasks) == list(EXPECTED["tasks"])


def test_a_resumed_0_2_0_pool_is_scheduled_and_the_plan_is_valid(tmp_path):
    from opportune.components.scheduler import solve_request

    kept = Journal(_copy(tmp_path), EXPECTED["epoch"]).load()
    assert kept is not None
    layer = TaskLayer(find_map("office"), "r", OPTIONS)
    now = EXPECTED["now"]
    layer.restore(kept, now)
    layer.on_state(SimRobot(find_map("office"), "r", "Home").state(now), now)
    out = layer.step(now)
    assert out.solve is not None  # a restart solves the journal's schedule again
    request = out.solve
    reply = solve_request(request)
    assert validate_reply(request.subtasks, request.map, request.state, request.now_s, reply,
                          completed=request.completed) == []  # fmt: skip


@pytest.mark.parametrize("line", (RELEASE / "wire.jsonl").read_text().splitlines(), ids=lambda s: json.loads(s)["type"])
def test_each_message_a_0_2_0_peer_sends_decodes(line):
    record = json.loads(line)
    value = decode(record["json"], KINDS[record["type"]])
    if isinstance(value, Submit):
        assert value.request_id is None  # an older client's submit: no id, handled as before
    if isinstance(value, Accepted):
        assert value.task_id == "t1-DeliverDrink"


def _fields_0_2_0(kind: str, *path: str) -> set[str]:
    """The fields of a struct as 0.2.0 sent it (every field, none left out): the keys of the
    object at ``path`` in the fixture's message of ``kind``."""
    for line in (RELEASE / "wire.jsonl").read_text().splitlines():
        record = json.loads(line)
        if record["type"] == kind:
            value = json.loads(record["json"])
            for key in path:
                value = value[key]
            return set(value)
    raise AssertionError(f"no {kind} in the fixture")


def test_a_request_without_a_service_window_is_sent_as_0_2_0_reads_it():
    """0.2.0 refuses a field it does not know, a null one too: a request of this release with none
    of the later fields carries only fields 0.2.0 knows, and one with a service window says so."""
    known = _fields_0_2_0("Submit", "request")
    assert "earliest_service_s" not in known  # the fixture is 0.2.0's
    plain = TaskRequest(type="GoTo", owner="Ann", latest_end_s=900, params={"room": "Lab"}, note="", priority=None)
    sent = json.loads(encode(Submit(request=plain)))["request"]
    assert set(sent) <= known and None not in sent.values()
    assert decode(encode(plain), TaskRequest) == plain  # a missing field reads as its default
    served = msgspec.structs.replace(plain, earliest_service_s=600)
    assert set(json.loads(encode(served))) - known == {"earliest_service_s"}
