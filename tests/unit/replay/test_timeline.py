"""The timeline of a recording (components/replay/timeline.py): an interrupted subtask is the cause of its reschedule."""

from __future__ import annotations

from opportune.components.recorder.channels import (
    Channels,
    Record,
)
from opportune.components.recorder.writer import RecordingFile
from opportune.components.replay.reading import read_recording
from opportune.components.replay.timeline import timeline
from opportune.schemas.codec import encode


def sample_record(key: str, encoding: str, payload: bytes, log_ns: int, publish_ns: int | None) -> Record:
    record = Channels("r").sample(key, encoding, payload, log_ns, publish_ns)
    assert record is not None
    return record


def test_the_timeline_marks_an_interrupted_subtask_as_the_cause_of_the_reschedule(tmp_path):
    from opportune.schemas.schedule import Schedule, ScheduledSubtask
    from opportune.schemas.state import FinishedSubtask, RobotState, RunningSubtask

    def entry(sid: str, start: int, end: int) -> ScheduledSubtask:
        return ScheduledSubtask(
            subtask_id=sid, task_id=sid.split(".")[0], start_s=start, end_s=end,
            start_location="Home", end_location="Lab", priority=1,
        )  # fmt: skip

    s = 1_000_000_000
    path = tmp_path / "t.mcap"
    f = RecordingFile(path, {"robot": "r"})
    f.metadata("clock", {"epoch": "0.0", "speed": "1.0"})
    messages = [
        (1, "data/schedule", "opportune.Schedule", Schedule(entries=[entry("a.x", 0, 100), entry("b.y", 100, 200)])),
        (2, "data/state", "opportune.RobotState", RobotState(location="Home", running=RunningSubtask(subtask_id="a.x", started_at_s=2, expected_end_s=100, end_location="Lab"))),
        (50, "data/state", "opportune.RobotState", RobotState(location="Lab", finished=FinishedSubtask(subtask_id="a.x", outcome="interrupted", t_s=50))),
        (51, "data/schedule", "opportune.Schedule", Schedule(computed_at_s=51, entries=[entry("b.y", 51, 150), entry("a.x", 150, 250)])),
    ]  # fmt: skip
    for t, key, schema, value in messages:
        f.add(sample_record(f"opportune/r/{key}", f"application/json;{schema}", encode(value), t * s, None))
    f.close()
    tl = timeline(read_recording(path))
    assert [r.subtask_id for r in tl.rows.values()] == ["a.x", "b.y"]
    assert tl.rows["a.x"].executed == [(2.0, 50.0, "interrupted")]
    assert tl.rows["a.x"].plans == [(0, 100), (150, 250)]
    assert [(r.t_s, r.cause) for r in tl.reschedules] == [(1.0, ""), (51.0, "a.x interrupted")]
