"""The recorder's bounds (components/recorder/bounds.py): when a file splits, which files a
retention rule deletes, when the free-space floor stops and starts the recorder, how a split
recording's files are named and found again; and a deployment's [recording] options checked."""

from __future__ import annotations

from pathlib import Path

import msgspec
import pytest

from opportune.components.launcher.deployment import DeploymentError, load_deployment
from opportune.components.recorder.bounds import (
    DAY_S,
    MIB,
    Floor,
    Kept,
    Limits,
    expired,
    name_of,
    part_path,
    parts_of,
    recordings_in,
    resume_at,
    series_of,
    split_due,
)


def test_a_file_splits_at_its_size_or_its_duration_whichever_comes_first() -> None:
    lim = Limits(max_file_mib=1, max_file_minutes=10)
    assert split_due(lim, MIB - 1, opened_s=0, now_s=599) is None
    assert split_due(lim, MIB, opened_s=0, now_s=1) == "size"
    assert split_due(lim, 10, opened_s=100, now_s=700) == "duration"
    never = Limits(max_file_mib=0, max_file_minutes=0)
    assert split_due(never, 10**12, opened_s=0, now_s=10**9) is None


def test_the_files_of_a_split_recording_are_named_after_its_first_and_found_in_order(tmp_path: Path) -> None:
    first = tmp_path / "office-r1-20261223-093000.mcap"
    assert part_path(first, 1) == first
    assert part_path(first, 2).name == "office-r1-20261223-093000.002.mcap"
    assert name_of(part_path(first, 12)) == ("office-r1-20261223-093000", 12)
    assert name_of(first) == ("office-r1-20261223-093000", 1)
    files = [part_path(first, k) for k in (10, 2, 1, 3)] + [tmp_path / "other.mcap", tmp_path / "x.png"]
    assert parts_of(files, "office-r1-20261223-093000") == [part_path(first, k) for k in (1, 2, 3, 10)]
    found = recordings_in(files)
    assert list(found) == ["office-r1-20261223-093000", "other"]
    assert len(found["office-r1-20261223-093000"]) == 4


def test_retention_counts_every_run_of_one_deployment_and_robot_together() -> None:
    assert series_of("office-r1-20261223-093000") == "office-r1"
    assert series_of("office-r1-20261223-093000-2") == "office-r1"  # a restart within the same second
    assert series_of("office-r2-20261223-093000") == "office-r2"
    assert series_of("demo") == "demo"  # a name the recorder did not make: its own


def _files(ages_days: list[float], now: float) -> list[Kept]:
    return [Kept(Path(f"r-{k}.mcap"), now - age * DAY_S, 100) for k, age in enumerate(ages_days)]


def test_keep_n_files_deletes_the_oldest_and_never_the_one_being_written() -> None:
    now = 10 * DAY_S
    files = _files([5, 4, 3, 2, 1, 0], now)
    writing = files[-1].path
    gone = expired(files, Limits(keep_files=3, keep_days=0), now, writing)
    assert gone == [Path("r-0.mcap"), Path("r-1.mcap"), Path("r-2.mcap")]  # oldest first
    # the file being written is kept even when it looks oldest (a clock set back)
    odd = [Kept(Path("w.mcap"), 0.0, 1), *files]
    assert Path("w.mcap") not in expired(odd, Limits(keep_files=1, keep_days=0), now, Path("w.mcap"))
    assert expired(files, Limits(keep_files=0, keep_days=0), now, writing) == []


def test_keep_n_days_deletes_what_is_older() -> None:
    now = 30 * DAY_S
    files = _files([20, 8, 6.9, 0.5], now)
    assert expired(files, Limits(keep_files=0, keep_days=7), now, files[-1].path) == [Path("r-0.mcap"), Path("r-1.mcap")]
    # both rules: whichever deletes more
    assert expired(files, Limits(keep_files=1, keep_days=7), now, files[-1].path) == [
        Path("r-0.mcap"), Path("r-1.mcap"), Path("r-2.mcap"),
    ]  # fmt: skip


def test_the_floor_stops_once_and_starts_again_only_above_a_margin() -> None:
    lim = Limits(min_free_mib=100)
    floor = Floor.of(lim, chunk_bytes=64 * 1024)
    assert floor.start_at == resume_at(lim, 64 * 1024) == 125 * MIB
    assert floor.check(200 * MIB, 0) is None
    assert floor.check(99 * MIB, 1) == "stop"
    assert floor.check(50 * MIB, 2) is None  # said once
    assert floor.check(110 * MIB, 3) is None  # above the floor, below the margin: still stopped
    assert floor.stopped
    assert floor.check(125 * MIB, 4) == "start"
    assert floor.check(124 * MIB, 5) is None  # above the floor: writing
    # a write that found the disk full stops it too, once
    assert floor.stop(6) == "stop" and floor.stop(7) is None
    # no floor: stopped only by a full disk, started again once there are two chunks and a header
    zero = Floor.of(Limits(min_free_mib=0), chunk_bytes=64 * 1024)
    assert zero.check(0, 0) is None
    assert zero.stop(0) == "stop"
    assert zero.check(64 * 1024, 1) is None
    assert zero.check(256 * 1024, 2) == "start"


def _deployment(tmp_path: Path, recording: str) -> Path:
    path = tmp_path / "d.toml"
    path.write_text(
        f"""
speed = 60
[recording]
{recording}
[[peers]]
name = "scheduler"
kind = "scheduler"
[[peers]]
name = "task"
kind = "task"
[[peers]]
name = "subtask"
kind = "subtask"
[[peers]]
name = "user"
kind = "user"
""",
        encoding="utf-8",
    )
    return path


def test_a_deployments_recording_options_reach_its_recorder(tmp_path: Path) -> None:
    d = load_deployment(_deployment(tmp_path, "max_file_mib = 8\nkeep_files = 20\ncompression = 'lz4'"))
    recorder = next(p for p in d.file.peers if p.kind == "recorder")
    limits = msgspec.convert(recorder.config["limits"], Limits)
    assert (limits.max_file_mib, limits.keep_files, limits.compression) == (8, 20, "lz4")
    assert limits.max_file_minutes == Limits().max_file_minutes  # what it does not say: the default


@pytest.mark.parametrize(
    ("line", "said"),
    [
        ("max_file_mib = -1", "max_file_mib"),
        ("keep_days = 'a week'", "keep_days"),
        ("compression = 'gzip'", "compression"),
        ("max_bag_size = 10", "max_bag_size"),
    ],
)
def test_a_bad_recording_option_is_named_with_where_it_is(tmp_path: Path, line: str, said: str) -> None:
    with pytest.raises(DeploymentError) as caught:
        load_deployment(_deployment(tmp_path, line))
    text = str(caught.value)
    assert said in text and "d.toml" in text
