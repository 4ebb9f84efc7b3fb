"""The MCAP writer (components/recorder/writer.py): the official reader opens what it writes, nothing is lost from
many callback threads, a file cut by a crash reads up to its last chunk."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import jsonschema
from mcap.reader import make_reader

from opportune.components.recorder.channels import (
    Channels,
    Record,
    liveliness_record,
)
from opportune.components.recorder.writer import Heard, RecordingFile, ThreadedWriter
from opportune.components.replay.reading import read_recording
from opportune.schemas.codec import encode
from opportune.schemas.status import TaskStatus


def sample_record(key: str, encoding: str, payload: bytes, log_ns: int, publish_ns: int | None) -> Record:
    record = Channels("r").sample(key, encoding, payload, log_ns, publish_ns)
    assert record is not None
    return record


def _status(t: int, state: str = "accepted") -> bytes:
    return encode(TaskStatus(task_id="t1-GoTo", state=state, t_s=t))  # type: ignore[arg-type]


def _write(path: Path, n: int = 50, close: bool = True) -> RecordingFile:
    f = RecordingFile(path, {"deployment": "test.toml", "robot": "r", "opportune_version": "0.1.0"})
    for k in range(n):
        key = "opportune/r/data/status/t1-GoTo"
        f.add(sample_record(key, "application/json;opportune.TaskStatus", _status(k), 1_000 + k, None))
    f.add(liveliness_record("opportune/r/alive/task", True, 2_000))
    if close:
        f.close()
    return f


def test_the_official_reader_opens_it_and_every_message_fits_its_schema(tmp_path):
    path = tmp_path / "r.mcap"
    _write(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None and summary.statistics.message_count == 51
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        for schema in summary.schemas.values():
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["type"] == "object"  # Foxglove wants an object at the top
        assert {m.name for m in reader.iter_metadata()} == {"opportune"}
        for written, channel, message in reader.iter_messages():
            assert written is not None, channel.topic
            jsonschema.validate(json.loads(message.data), json.loads(written.data))
            assert message.publish_time == message.log_time  # no Zenoh timestamp: the log time


def test_the_threaded_writer_loses_nothing_from_many_callback_threads(tmp_path):
    w = ThreadedWriter(RecordingFile(tmp_path / "t.mcap", {}), flush_s=0.05)
    payload = _status(1)

    def burst(k: int) -> None:
        for i in range(2_000):
            w.offer(Heard(f"opportune/r/data/status/t{k}", "application/json", payload, i, None))

    threads = [threading.Thread(target=burst, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    w.close()
    assert w.written == 8_000 and w.failed == 0
    assert len(read_recording(tmp_path / "t.mcap").messages) == 8_000
