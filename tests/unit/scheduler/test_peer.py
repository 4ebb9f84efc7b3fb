"""The scheduler peer's glue on the real layer classes (components/layer/testing.py), without processes."""

from __future__ import annotations

from opportune.components.layer.testing import MockLayer
from opportune.components.scheduler.peer import SchedulerPeer
from opportune.schemas.common import Error


def test_the_scheduler_answers_a_payload_that_does_not_decode_with_an_error_and_its_place():
    with MockLayer(SchedulerPeer, {"robot": "r", "name": "scheduler"}) as scheduler:
        # nested a hundred thousand deep: refused at the first level that is not what it should be
        query = scheduler.query("above", None, raw=b'{"subtasks": ' + b"[" * 100_000 + b"]" * 100_000 + b"}")
        truncated = scheduler.query("above", None, raw=b'{"subtasks": [')
        scheduler.run()
        (error,) = scheduler.replies(query)
        assert isinstance(error, Error) and (error.code, error.where) == ("invalid_field", "$.subtasks[0]")
        (error,) = scheduler.replies(truncated)
        assert isinstance(error, Error) and (error.code, error.where) == ("malformed_json", "$")
