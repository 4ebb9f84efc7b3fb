"""A recording's files kept within bounds (components/recorder/rotation.py), without processes:
a fake clock and a fake free-space figure drive the splits, the retention rule and the floor;
every file is read back by the official reader, and the files together as one recording."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest
from mcap.reader import make_reader

from opportune.components.recorder.bounds import MIB, Limits
from opportune.components.recorder.channels import Channels, Record
from opportune.components.recorder.rotation import Rotation
from opportune.components.replay.reading import read_file, read_recording
from opportune.schemas.codec import encode
from opportune.schemas.status import TaskStatus

META = {"deployment": "t.toml", "robot": "r", "opportune_version": "0"}
KEY = "opportune/r/data/status/t1-GoTo"


def _record(k: int) -> Record:
    payload = encode(TaskStatus(task_id="t1-GoTo", state="accepted", t_s=k))
    record = Channels("r").sample(KEY, "application/json;opportune.TaskStatus", payload, 1_000_000 + k, None)
    assert record is not None
    return record


class World:
    """The clocks and the disk the rotation sees."""

    def __init__(self) -> None:
        self.t = 0.0
        self.free = 10_000 * MIB
        self.said: list[tuple[str, str]] = []

    def rotation(self, first: Path, limits: Limits, chunk_bytes: int = 1024) -> Rotation:
        return Rotation(
            first, META, limits, chunk_bytes=chunk_bytes, say=lambda k, t: self.said.append((k, t)),
            free=lambda _p: self.free, clock=lambda: self.t, wall=lambda: 1e9 + self.t,
        )  # fmt: skip


def _official(path: Path) -> int:
    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


def test_a_recording_splits_by_duration_and_reads_back_as_one(tmp_path: Path) -> None:
    w = World()
    first = tmp_path / "t-r-20261223-093000.mcap"
    rot = w.rotation(first, Limits(max_file_mib=0, max_file_minutes=1, keep_days=0))
    rot.metadata("clock", {"epoch": "1.0", "speed": "60"})
    for k in range(30):
        rot.add(_record(k))
        w.t += 10  # a message every 10 s: a file a minute
        rot.flush()
    rot.close()
    assert len(rot.files) >= 4 and rot.files[0] == first
    assert [k for k, _ in w.said].count("split") == len(rot.files) - 1
    counts = [_official(p) for p in rot.files]  # each file whole, with its summary
    assert sum(counts) == 30 and all(counts[:-1])  # the last one started as the run ended
    every = read_recording(first)  # the first file stands for all of them
    assert [m.json()["t_s"] for m in every.messages] == list(range(30))
    assert every.files == rot.files and every.complete and not every.problem
    assert every.clock() == (1.0, 60.0)
    assert read_recording(tmp_path).files == rot.files  # the folder, too
    # each file carries the recording's metadata: a later one reads alone
    alone = read_file(rot.files[-1])
    assert alone.metadata["opportune"]["robot"] == "r" and alone.clock() == (1.0, 60.0)
    assert alone.metadata["part"]["part"] == str(len(rot.files))


def test_a_recording_splits_by_size(tmp_path: Path) -> None:
    w = World()
    rot = w.rotation(tmp_path / "s.mcap", Limits(max_file_mib=4 / 1024, max_file_minutes=0, keep_days=0))
    for k in range(400):
        rot.add(_record(k))
        if k % 10 == 9:
            rot.flush()
    rot.close()
    assert len(rot.files) >= 3
    sizes = [p.stat().st_size for p in rot.files]
    one = w.rotation(tmp_path / "one.mcap", Limits(max_file_mib=0, keep_days=0))
    one.add(_record(0))
    one.close()
    overhead = (tmp_path / "one.mcap").stat().st_size  # header, schema, metadata, summary
    # each file ends at the limit, give or take the chunk that crossed it, and the summary
    assert all(4 * 1024 <= s <= 4 * 1024 + 1024 + overhead for s in sizes[:-1]), (sizes, overhead)
    assert len(read_recording(tmp_path / "s.mcap").messages) == 400


def test_retention_deletes_the_oldest_files_of_the_series_and_keeps_the_others(tmp_path: Path) -> None:
    old = []
    for k in range(5):  # earlier runs of the same deployment and robot, a day apart
        p = tmp_path / f"t-r-2026121{k}-090000.mcap"
        p.write_bytes(b"x")
        os.utime(p, (1e9 - (5 - k) * 86_400, 1e9 - (5 - k) * 86_400))
        old.append(p)
    other = tmp_path / "t-r2-20261210-090000.mcap"  # another robot's: never counted
    other.write_bytes(b"x")
    os.utime(other, (1, 1))
    w = World()
    rot = w.rotation(tmp_path / "t-r-20261223-093000.mcap", Limits(keep_files=3, keep_days=0))
    assert [p.exists() for p in old] == [False, False, False, True, True]  # the new file and the two newest
    assert other.exists()
    assert sorted(rot.deleted) == sorted(old[:3])
    rot.close()
    w.t += 1
    # by age: files older than 2 days go at the next look, the one being written stays
    rot2 = w.rotation(tmp_path / "t-r-20261223-100000.mcap", Limits(keep_files=0, keep_days=2))
    assert not old[3].exists()  # 2 days old and more
    assert old[4].exists() and rot2.path.exists()
    rot2.close()


def test_below_the_floor_it_stops_once_says_so_and_starts_again_by_itself(tmp_path: Path) -> None:
    w = World()
    rot = w.rotation(tmp_path / "f.mcap", Limits(min_free_mib=100, max_file_minutes=0, keep_days=0))
    for k in range(10):
        rot.add(_record(k))
    w.free = 50 * MIB
    w.t += 2
    rot.flush()
    assert [k for k, _ in w.said] == ["stop"]
    assert "below the floor of 100 MiB" in w.said[0][1]
    for k in range(10, 20):  # while stopped: counted, not written
        rot.add(_record(k))
        w.t += 2
        rot.flush()
    assert [k for k, _ in w.said] == ["stop"]  # said once
    assert _official(rot.files[0]) == 10  # the file so far is finished, with its summary
    w.free = 110 * MIB  # above the floor, within the margin: still stopped
    w.t += 2
    rot.flush()
    assert rot.file is None
    w.free = 200 * MIB
    w.t += 2
    rot.flush()
    assert [k for k, _ in w.said] == ["stop", "start"]
    assert "10 messages" in w.said[1][1]
    for k in range(20, 25):
        rot.add(_record(k))
    rot.close()
    assert len(rot.files) == 2 and rot.dropped == 10
    got = [m.json()["t_s"] for m in read_recording(rot.files[0]).messages]
    assert got == [*range(10), *range(20, 25)]


def test_a_full_disk_mid_write_stops_the_recorder_and_the_file_still_reads(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    w = World()
    rot = w.rotation(tmp_path / "full.mcap", Limits(min_free_mib=0, max_file_minutes=0, keep_days=0))
    for k in range(5):
        rot.add(_record(k))
    rot.flush()
    assert rot.file is not None
    real_add = rot.file.add

    def full(_record: Record) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(rot.file, "add", full)  # the disk fills under the open file
    rot.add(_record(5))
    assert [k for k, _ in w.said] == ["stop"] and "is full" in w.said[0][1]
    del real_add
    w.free = 0
    w.t += 2
    rot.flush()
    assert [k for k, _ in w.said] == ["stop"]
    w.free = 10 * MIB
    w.t += 2
    rot.flush()
    assert [k for k, _ in w.said] == ["stop", "start"]
    rot.add(_record(6))
    rot.close()
    assert [m.json()["t_s"] for m in read_recording(tmp_path / "full.mcap").messages] == [0, 1, 2, 3, 4, 6]


def test_a_disk_below_the_floor_at_the_start_writes_nothing_until_there_is_room(tmp_path: Path) -> None:
    w = World()
    w.free = 1 * MIB
    rot = w.rotation(tmp_path / "late.mcap", Limits(min_free_mib=10, keep_days=0))
    assert rot.file is None and [k for k, _ in w.said] == ["stop"]
    rot.add(_record(0))
    w.free = 100 * MIB
    w.t += 2
    rot.flush()
    rot.add(_record(1))
    rot.close()
    assert rot.files == [tmp_path / "late.mcap"]
    assert [m.json()["t_s"] for m in read_recording(tmp_path / "late.mcap").messages] == [1]


def test_a_split_recording_reads_from_any_file_and_a_folder_of_two_is_refused_saying_so(tmp_path: Path) -> None:
    import pytest

    from opportune.components.replay.reading import RecordingError

    w = World()
    first = tmp_path / "t-r-20261223-093000.mcap"
    rot = w.rotation(first, Limits(max_file_mib=0, max_file_minutes=1, keep_days=0))
    for k in range(12):
        rot.add(_record(k))
        w.t += 20
        rot.flush()
    rot.close()
    assert len(rot.files) >= 3
    first.unlink()  # retention took the first file: the rest is still one recording
    rest = read_recording(rot.files[-1])
    assert rest.files == rot.files[1:] and len(rest.messages) == 12 - _official_count(first, rot)
    other = w.rotation(tmp_path / "t-r-20261224-093000.mcap", Limits(keep_days=0))
    other.add(_record(99))
    other.close()
    with pytest.raises(RecordingError) as caught:
        read_recording(tmp_path)
    assert "2 recordings" in str(caught.value) and "name one of its files" in str(caught.value)


def _official_count(deleted: Path, rot: Rotation) -> int:
    """How many messages the deleted first file held: those before the second file's first."""
    second = read_file(rot.files[1])
    return min(m.json()["t_s"] for m in second.messages)
