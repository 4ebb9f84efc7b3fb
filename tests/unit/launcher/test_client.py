"""What a client makes of a launcher's clock answer (srv/clock): no Zenoh, the answer by hand."""

from __future__ import annotations

import pytest

from opportune.components.launcher.client import told_of
from opportune.schemas.clock import ClockStart

EPOCH = 1_800_000_000.0


def _start(**day: object) -> ClockStart:
    return ClockStart(epoch=EPOCH, speed=60.0, host="local", answered_at=EPOCH + 100.0, **day)  # type: ignore[arg-type]


def test_the_epoch_moves_onto_this_machines_clock_by_the_offset_of_the_round_trips_middle():
    # asked at 90 and heard at 92 on this machine's clock, answered at 100 on the launcher's:
    # the launcher's clock is 9 s ahead (within the round trip's 2 s), so the epoch is 9 s earlier here
    told = told_of(_start(), asked_at=EPOCH + 90.0, heard_at=EPOCH + 92.0)
    assert told.offset_s == pytest.approx(9.0)
    assert told.clock.epoch == pytest.approx(EPOCH - 9.0) and told.clock.speed == 60.0
    assert told.clock.now(wall=EPOCH + 91.0) == pytest.approx(100.0 * 60)  # the launcher's mission time then


def test_the_day_is_the_launchers_zone_and_origin():
    origin = 1_799_971_200.0  # 09:00 in Tokyo that day (00:00 UTC)
    told = told_of(_start(timezone="Asia/Tokyo", origin=origin, stated=True), EPOCH + 99.0, EPOCH + 101.0)
    assert told.day is not None
    assert (told.day.timezone, told.day.origin, told.day.stated) == ("Asia/Tokyo", origin, True)
    assert told.day.clock(30 * 60) == "09:30"  # mission 30:00, said in the building's time


def test_a_launcher_that_says_no_day_or_an_unknown_zone_gives_mission_times_only():
    assert told_of(_start(), EPOCH, EPOCH).day is None  # an older launcher: no timezone in its answer
    assert told_of(_start(timezone="Mars/Olympus_Mons", origin=EPOCH), EPOCH, EPOCH).day is None
