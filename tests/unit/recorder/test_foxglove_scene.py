"""Wire records as Foxglove's (components/recorder/foxglove_scene.py): a peer's log line and a
task's status become foxglove.Log lines named robot/peer, for the Log panel."""

from __future__ import annotations

import msgspec

from opportune.components.recorder.channels import Record
from opportune.components.recorder.foxglove_scene import LOG_TOPIC, FoxgloveView
from opportune.schemas.codec import encode
from opportune.schemas.logs import LogLine
from opportune.schemas.status import TaskStatus

NS = 1_800_000_000_123_000_000


def _record(topic: str, value: msgspec.Struct) -> Record:
    return Record(topic=topic, schema="", message_encoding="json", log_time_ns=NS, publish_time_ns=NS,
                  data=encode(value))  # fmt: skip


def test_a_peers_log_line_is_a_foxglove_log_of_that_peer():
    line = LogLine(peer="task", level="WARNING", message="the scheduler is gone", t_s=30, file="peer.py", line=88)
    (out,) = FoxgloveView(None).records(_record("opportune/r7/data/log", line))
    assert out.topic == LOG_TOPIC and out.schema == "foxglove.Log"
    log = msgspec.json.decode(out.data)
    assert (log["level"], log["name"], log["message"], log["file"], log["line"]) == (
        3, "r7/task", "the scheduler is gone", "peer.py", 88)
    assert log["timestamp"] == {"sec": NS // 10**9, "nsec": NS % 10**9}
    debug = LogLine(peer="subtask", level="DEBUG", message="tick")
    assert msgspec.json.decode(FoxgloveView(None).records(_record("opportune/r7/data/log", debug))[0].data)["level"] == 1


def test_a_rejected_status_is_an_error_line_of_the_user_layer():
    status = TaskStatus(task_id="t3-Transport", state="rejected", t_s=40, reason="request.params: needs 'from'")
    (out,) = FoxgloveView(None).records(_record("opportune/r7/data/status/t3-Transport", status))
    log = msgspec.json.decode(out.data)
    assert (log["level"], log["name"]) == (4, "r7/user") and log["message"].startswith("t3-Transport rejected")
