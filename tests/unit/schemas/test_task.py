"""Task and subtask types (schemas/task.py): old payloads without the soft fields still decode."""

from __future__ import annotations

import msgspec

from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.task import Subtask, TaskRequest


def test_old_payloads_without_the_soft_fields_still_decode():
    old = {
        "id": "a.v",
        "task_id": "a",
        "type": "Visit",
        "owner": "A",
        "start_location": "Home",
        "end_location": "Home",
        "earliest_start_s": 0,
        "latest_end_s": 60,
        "priority": 1,
        "operation_s": 60,
    }
    s = msgspec.json.decode(msgspec.json.encode(old), type=Subtask)
    assert s.late_cost_per_min is None and s.latest_end_hard_s is None
    entry = {k: old[k] for k in ("task_id", "start_location", "end_location", "priority")}
    e = msgspec.convert({**entry, "subtask_id": "a.v", "start_s": 0, "end_s": 60}, ScheduledSubtask)
    assert e.late_s == 0
    r = msgspec.convert({"type": "GoTo", "owner": "A", "latest_end_s": 60}, TaskRequest)
    assert r.late_cost_per_min is None
