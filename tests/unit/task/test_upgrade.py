"""An upgrade: what Opportune 0.2.0 wrote is read by this version (issue 25, item 5).

The files in tests/fixtures/release-0.2.0/ were written by 0.2.0's own code (make.py there says
how, and at which commit); they are kept as made.  A journal a 0.2.0 task layer left is resumed
by this one, every task in its state, and the messages a 0.2.0 peer sends decode here."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import UnionType

import pytest

from opportune.components.domain.building import find_map
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.task.journal import Journal
from opportune.components.verify.validator import validate_reply
from opportune.schemas.clock import ClockStart
from opportune.schemas.codec import decode
from opportune.schemas.pool import Snapshot, TaskPool
from opportune.schemas.requests import Accepted, Submit, UserReply, UserRequest
from opportune.schemas.status import TaskStatus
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
