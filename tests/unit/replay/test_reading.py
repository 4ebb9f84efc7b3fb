"""Reading a recording back (components/replay/reading.py): damaged chunks skipped and counted (issue 14), a cut
file read to its last chunk, a bad file named, the committed demo naming no path of its machine.

The damage is the issue's: 8 bytes overwritten a third of the way into the committed demo recording
(tests/damaged.py)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from opportune.components.cli import main
from opportune.components.recorder.channels import (
    Channels,
    Record,
    liveliness_record,
)
from opportune.components.recorder.writer import RecordingFile
from opportune.components.replay.reading import RecordingError, read_recording
from opportune.schemas.codec import encode
from opportune.schemas.status import TaskStatus
from tests.conftest import ROOT
from tests.damaged import chunks, damaged_demo

DEMO = ROOT / "recordings" / "demo.mcap"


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


def test_the_committed_demo_recording_names_no_path_of_the_machine_it_was_made_on():
    data = (ROOT / "recordings" / "demo.mcap").read_bytes()
    for marker in (b"/work/", b"/home/", b"/tmp/", b"/root/", b"site-packages"):
        assert marker not in data, marker


def test_a_damaged_chunk_is_skipped_and_counted_and_the_rest_read(tmp_path):
    whole = read_recording(DEMO)
    path, _ = damaged_demo(tmp_path)
    rec = read_recording(path)
    assert rec.complete and rec.damaged_chunks == 1
    assert "1 damaged part(s) skipped" in rec.problem and f"{len(chunks(DEMO))} chunks seen" in rec.problem
    assert 0 < len(rec.messages) < len(whole.messages)
    assert {m.topic for m in rec.messages} <= set(whole.channels)
    assert rec.metadata == whole.metadata  # outside the chunks: all of it
    assert [m.log_time_ns for m in rec.messages] == sorted(m.log_time_ns for m in rec.messages)


def test_damage_in_a_recording_without_summary_is_skipped_too(tmp_path):
    """A cut file that is damaged as well: the walk finds the next chunk by itself."""
    path, offset = damaged_demo(tmp_path, at=0.2)
    data = path.read_bytes()
    last_start, last_length = chunks(path)[-1]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: last_start + last_length])  # no summary, no footer
    rec = read_recording(cut)
    assert not rec.complete and rec.damaged_chunks == 1 and "cut" in rec.problem
    assert len(rec.messages) > 0.6 * len(read_recording(DEMO).messages)


def test_a_damaged_chunk_length_does_not_stop_the_walk(tmp_path):
    """Without a summary to say where the next chunk starts, the walk looks for it."""
    data = bytearray(DEMO.read_bytes())
    found = chunks(DEMO)
    start, _ = found[len(found) // 3]
    data[start + 1 : start + 9] = (2**40).to_bytes(8, "little")  # a record length past the end of the file
    last_start, last_length = found[-1]
    cut = tmp_path / "length.mcap"
    cut.write_bytes(bytes(data[: last_start + last_length]))
    rec = read_recording(cut)
    assert rec.damaged_chunks == 1 and "not a record" in rec.problem
    assert len(rec.messages) > 0.6 * len(read_recording(DEMO).messages)


def test_nothing_readable_is_an_error_naming_the_file(tmp_path, capsys):
    copy = tmp_path / "ruined.mcap"
    shutil.copyfile(DEMO, copy)
    data = bytearray(copy.read_bytes())
    footer = data[-8 - 29 :]  # the footer record (opcode, length, summary start, ...) and the magic
    end = int.from_bytes(footer[9:17], "little")  # where the summary starts
    data[8:end] = b"\0" * (end - 8)  # every record of the data section; the summary is left whole
    copy.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="ruined.mcap"):
        read_recording(copy)
    assert main(["inspect", str(copy)]) == 2 and "damaged_recording" in capsys.readouterr().err


def test_a_recording_cut_by_a_crash_reads_up_to_its_last_chunk(tmp_path):
    path = tmp_path / "cut.mcap"
    f = _write(path, n=200, close=False)
    f.flush()  # what the writer thread does every half second
    size = path.stat().st_size
    f.add(sample_record("opportune/r/data/status/t1-GoTo", "", _status(9), 9_000, None))  # in memory only: lost
    cut = tmp_path / "copy.mcap"
    shutil.copyfile(path, cut)  # the file as a SIGKILL would leave it
    assert cut.stat().st_size == size
    rec = read_recording(cut)
    assert not rec.complete and "cut" in rec.problem
    assert len(rec.messages) == 201
    assert rec.metadata["opportune"]["robot"] == "r"


@pytest.mark.parametrize(
    ("content", "code"),
    [(None, "file_not_found"), (b"hello", "not_mcap"), (b"\x89MCAP0\r\n" + b"\0" * 3, "damaged_recording")],
)
def test_a_bad_recording_names_the_file_and_what_is_wrong(tmp_path, content, code, capsys):
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(RecordingError) as err:
        read_recording(path)
    assert err.value.errors[0].code == code and err.value.errors[0].where == str(path)
    assert main(["inspect", str(path)]) == 2
    assert str(path) in capsys.readouterr().err
