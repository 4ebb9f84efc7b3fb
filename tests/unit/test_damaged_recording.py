"""Recordings with damaged chunks (issue 14): every whole chunk is read, the bad
ones are skipped and counted, the commands say so, and only a recording with
nothing readable is an error (exit code 2).

The damage is the issue's: 8 bytes overwritten a third of the way into the
committed demo recording (moved on to the first chunk's compressed data at or
after that point, so that it always hits a chunk and not an index, which no
reader needs).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from opportune.components.replay.reading import RecordingError, read_recording
from tests.conftest import ROOT
from tests.damaged import chunks, damaged_demo

DEMO = ROOT / "recordings" / "demo.mcap"
OPPORTUNE = [sys.executable, "-m", "opportune.components.cli"]
def _opportune(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*OPPORTUNE, *args], cwd=cwd, capture_output=True, text=True, timeout=300)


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


@pytest.mark.parametrize("command", [["inspect"], ["plot", "-o", "demo.png"], ["replay", "--check"]])
def test_the_commands_read_a_damaged_recording_and_say_what_they_skipped(tmp_path, command):
    path, offset = damaged_demo(tmp_path)
    r = _opportune(command[0], str(path), *command[1:], cwd=tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "Traceback" not in out and "ZstdError" not in out.split("skipped")[0], out
    assert "damaged part(s) skipped" in out and "at byte" in out, out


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


def test_nothing_readable_is_an_error_naming_the_file(tmp_path):
    copy = tmp_path / "ruined.mcap"
    shutil.copyfile(DEMO, copy)
    data = bytearray(copy.read_bytes())
    footer = data[-8 - 29 :]  # the footer record (opcode, length, summary start, ...) and the magic
    end = int.from_bytes(footer[9:17], "little")  # where the summary starts
    data[8:end] = b"\0" * (end - 8)  # every record of the data section; the summary is left whole
    copy.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="ruined.mcap"):
        read_recording(copy)
    r = _opportune("inspect", str(copy), cwd=tmp_path)
    assert r.returncode == 2 and "damaged_recording" in r.stderr
