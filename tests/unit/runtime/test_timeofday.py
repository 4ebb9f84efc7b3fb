"""Times of day beside mission times: the deployment's day, and windows as people say them."""

from __future__ import annotations

from datetime import datetime
from zoneinfo import ZoneInfo

import pytest

from opportune.components.runtime.timeofday import (
    MissionDay,
    TimeError,
    annotate,
    day_from_metadata,
    mission_day,
    read_deadline,
    read_window,
    say_span,
    say_time,
)

MADRID = ZoneInfo("Europe/Madrid")


NINE = datetime(2026, 3, 2, 9, 0, tzinfo=MADRID).timestamp()  # a Monday, 09:00 in Madrid


DAY = MissionDay(origin=NINE, timezone="Europe/Madrid", speed=60, stated=True)


def test_a_stated_mission_start_is_that_time_of_day_on_the_day_the_clock_starts():
    epoch = datetime(2026, 3, 2, 14, 37, 12, tzinfo=MADRID).timestamp()  # the real start, after lunch
    day = mission_day(epoch, 60, "Europe/Madrid", "09:00")
    assert day.origin == NINE and day.stated
    assert day.clock(0) == "09:00" and day.clock(3600 + 30, seconds=True) == "10:00:30"
    assert day.describe() == (
        "mission 0:00 is 09:00:00 Europe/Madrid on Mon 02 Mar 2026; x60: a real second is 60 mission seconds"
    )


def test_without_a_stated_start_mission_time_0_is_the_epoch_to_the_whole_second():
    epoch = datetime(2026, 3, 2, 14, 37, 12, 700000, tzinfo=MADRID).timestamp()
    day = mission_day(epoch, 1, "Europe/Madrid")
    assert day.clock(0, seconds=True) == "14:37:12" and not day.stated
    assert day.describe().endswith("; the real clock")


def test_an_iso_mission_start_keeps_its_own_date_and_offset():
    day = mission_day(NINE, 60, "Europe/Madrid", "2026-03-02T08:00:00+00:00")  # 09:00 in Madrid
    assert day.origin == NINE


def test_windows_as_times_of_day_relative_mission_seconds_and_iso():
    now = 1800  # 09:30
    assert read_window("10:00-10:30", now, DAY) == (3600, 5400)
    assert read_window("+0:+900", now, DAY) == (1800, 2700)
    assert read_window("+0:+15m", now, DAY) == (1800, 2700)
    assert read_window("0:900", now, None) == (0, 900)  # mission seconds need no day
    assert read_window("2026-03-02T10:00/2026-03-02T10:30", now, DAY) == (3600, 5400)
    assert read_window("2026-03-02T09:00:00Z/2026-03-02T09:30:00Z", now, DAY) == (3600, 5400)  # UTC
    assert read_deadline("10:30", now, DAY) == (1800, 5400)
    assert read_deadline("+2h", now, DAY) == (1800, 1800 + 7200)
    # a start before mission time 0 is mission time 0
    assert read_window("08:00-10:00", now, DAY) == (0, 3600)


def test_a_time_of_day_is_the_one_nearest_to_now():
    late = 14 * 3600  # 23:00
    assert read_deadline("01:00", late, DAY) == (late, 16 * 3600)  # tomorrow's 01:00
    assert read_window("23:30-00:30", late, DAY) == (late + 1800, late + 5400)  # across midnight


def test_bad_windows_say_what_is_expected():
    for text in ("soon", "10-11", "25:00-26:00", "10:00-"):
        with pytest.raises(TimeError, match="window|time of day"):
            read_window(text, 0, DAY)
    with pytest.raises(TimeError, match="time of day is not known"):
        read_window("10:00-10:30", 0, None)


def test_times_are_said_both_ways_when_the_day_is_known():
    assert say_time(180, DAY) == "09:03 (mission 3:00)"
    assert say_time(180, None) == "mission 3:00"
    assert say_span(60, 420, DAY) == "09:01-09:07 (mission 1:00-7:00)"
    assert say_time(-60, DAY) == "08:59 (before mission time 0)"
    assert DAY.clock(16 * 3600) == "Tue 03 Mar 01:00"  # another day says its date
    reason = "too late: the robot is free at mission 1:00, and operation 60 s end at mission 1:02:00"
    assert annotate(reason, DAY) == (
        "too late: the robot is free at mission 1:00 (09:01), and operation 60 s end at mission 1:02:00 (10:02)"
    )
    assert annotate(reason, None) == reason


def test_a_recordings_day_comes_from_its_clock_metadata():
    meta = {"epoch": repr(NINE + 0.3), "speed": "60.0", "timezone": "Europe/Madrid", "origin": repr(NINE)}
    assert day_from_metadata(meta) == MissionDay(origin=NINE, timezone="Europe/Madrid", speed=60.0)
    assert day_from_metadata({"epoch": "1.0", "speed": "60.0"}) is None  # an older recording


def test_an_unknown_time_zone_names_close_ones():
    with pytest.raises(TimeError, match="Europe/Madrid"):
        mission_day(NINE, 1, "madrid")
