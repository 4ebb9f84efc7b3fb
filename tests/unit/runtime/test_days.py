"""Days, not mornings (issue 25, item 4): windows that name another day or cross midnight, and a
daylight-saving change in the deployment's zone during the run (Europe/Madrid, whose clocks go
forward on Sun 29 Mar 2026 at 02:00 and back on Sun 25 Oct 2026 at 03:00)."""

from __future__ import annotations

from datetime import datetime
from zoneinfo import ZoneInfo

import pytest

from opportune.components.runtime.timeofday import MissionDay, TimeError, read_deadline, read_window

MADRID = ZoneInfo("Europe/Madrid")
H = 3600


def _day(year: int, month: int, day: int, hour: int = 0, minute: int = 0) -> MissionDay:
    origin = datetime(year, month, day, hour, minute, tzinfo=MADRID).timestamp()
    return MissionDay(origin=origin, timezone="Europe/Madrid", speed=60, stated=True)


WINTER = _day(2026, 3, 2, 9, 0)  # Mon 02 Mar 2026, 09:00: no change for weeks
SPRING = _day(2026, 3, 28, 9, 0)  # Sat 28 Mar 2026, 09:00: the clocks go forward tonight
AUTUMN = _day(2026, 10, 24, 9, 0)  # Sat 24 Oct 2026, 09:00: the clocks go back tonight


def test_a_named_day_and_an_iso_date_over_days():
    now = 2 * H  # Mon 11:00
    assert read_deadline("tomorrow 09:00", now, WINTER) == (now, 24 * H)
    assert read_deadline("Tomorrow 9:00", now, WINTER) == (now, 24 * H)
    assert read_deadline("today 18:00", now, WINTER) == (now, 9 * H)
    assert read_deadline("wednesday 09:00", now, WINTER) == (now, 48 * H)
    assert read_deadline("mon 10:00", now, WINTER) == (now, 7 * 24 * H + H)  # today's is past: next week's
    assert read_deadline("mon 12:00", now, WINTER) == (now, 3 * H)  # still to come today
    assert read_deadline("2026-03-05T09:00", now, WINTER) == (now, 3 * 24 * H)
    assert read_deadline("2026-03-05 09:00", now, WINTER) == (now, 3 * 24 * H)
    assert read_deadline("+2d", now, WINTER) == (now, now + 48 * H)
    assert read_window("tomorrow 09:00-10:30", now, WINTER) == (24 * H, 25 * H + 1800)
    assert read_window("tomorrow 09:00/friday 12:00", now, WINTER) == (24 * H, 4 * 24 * H + 3 * H)
    assert read_window("tomorrow 23:00-01:00", now, WINTER) == (38 * H, 40 * H)  # across the next midnight
    assert WINTER.clock(24 * H) == "Tue 03 Mar 09:00"


def test_the_night_the_clocks_go_forward_is_an_hour_shorter():
    now = 14 * H  # Sat 23:00 CET
    # Sunday 09:00 CEST is 23 hours after Saturday 09:00 CET
    assert read_deadline("tomorrow 09:00", now, SPRING) == (now, 23 * H)
    assert read_deadline("09:00", now, SPRING) == (now, 23 * H)  # the 09:00 nearest to now
    assert SPRING.clock(23 * H) == "Sun 29 Mar 09:00"
    # 01:00 CET to 04:00 CEST: two hours of mission time, not three
    start, end = read_window("01:00-04:00", now, SPRING)
    assert (start, end) == (16 * H, 18 * H)
    assert read_window("23:30-03:30", now, SPRING) == (14 * H + 1800, 17 * H + 1800)
    assert read_window("sat 23:30/sun 03:30", now, SPRING) == (14 * H + 1800, 17 * H + 1800)


def test_a_time_the_clocks_skip_is_refused_saying_so():
    with pytest.raises(TimeError, match=r"02:30 does not exist on Sun 29 Mar 2026 in Europe/Madrid: the clocks go forward"):
        read_deadline("02:30", 14 * H, SPRING)
    with pytest.raises(TimeError, match="does not exist"):
        read_window("tomorrow 02:15-05:00", 2 * H, SPRING)
    with pytest.raises(TimeError, match="does not exist"):
        read_deadline("2026-03-29T02:30", 2 * H, SPRING)  # without an offset: the building's clock
    assert read_deadline("2026-03-29T02:30+01:00", 2 * H, SPRING)[1] == 17 * H + 1800  # with one: that instant


def test_the_night_the_clocks_go_back_is_an_hour_longer_and_a_doubled_time_is_its_first():
    now = 14 * H  # Sat 23:00 CEST
    assert read_deadline("tomorrow 09:00", now, AUTUMN) == (now, 25 * H)
    assert read_window("01:00-04:00", now, AUTUMN) == (16 * H, 20 * H)  # four hours of mission time
    assert read_deadline("02:30", now, AUTUMN) == (now, 17 * H + 1800)  # 02:30 CEST, the first of the two
    assert AUTUMN.clock(25 * H) == "Sun 25 Oct 09:00"


def test_bad_named_days_say_what_is_expected():
    for text in ("someday 09:00", "tomorrow", "tomorrow 25:00"):
        with pytest.raises(TimeError):
            read_deadline(text, 0, WINTER)
    with pytest.raises(TimeError, match="time of day is not known"):
        read_deadline("tomorrow 09:00", 0, None)


def test_a_pool_over_two_days_is_scheduled_each_task_in_its_window(office):
    """Mission time over days: a task for tomorrow morning beside one for this afternoon and one
    for the day after, read as a person says them, scheduled by the real scheduler and checked
    by the validator (the plan's times in mission seconds, days apart)."""
    from opportune.components.domain.catalog import find_catalog
    from opportune.components.scheduler import solve_request
    from opportune.components.subtask.robot import SimRobot
    from opportune.components.task.core import TaskLayer
    from opportune.components.user.core import UserLayer
    from opportune.components.verify.validator import validate_reply
    from opportune.schemas.requests import Accepted
    from opportune.schemas.solve import Scheduled
    from opportune.schemas.task import TaskRequest
    from tests.unit.cores import OPTIONS

    now = 2 * H  # Mon 11:00
    user, layer = UserLayer(find_catalog(), office), TaskLayer(office, "r", OPTIONS)
    layer.on_state(SimRobot(office, "r", "Home").state(now), now)
    windows = {"Lab": "tomorrow 09:00-10:00", "Office101": "today 15:00-16:00", "Kitchen": "wednesday 23:30-00:30"}
    for room, window in windows.items():
        start, end = read_window(window, now, WINTER)
        request = TaskRequest(type="GoTo", owner="Ann", earliest_start_s=start, latest_end_s=end, params={"room": room})
        _, task = user.new_task(request, now)
        assert isinstance(layer.add(task, now), Accepted)  # type: ignore[arg-type]
    out = layer.step(now)
    assert out.solve is not None
    reply = solve_request(out.solve)
    assert isinstance(reply, Scheduled) and len(reply.entries) == 3
    assert validate_reply(out.solve.subtasks, office, out.solve.state, now, reply) == []
    ends = sorted(e.end_s for e in reply.entries)
    assert 6 * H <= ends[0] <= 7 * H  # this afternoon, 15:00-16:00
    assert 24 * H <= ends[1] <= 25 * H  # tomorrow, 09:00-10:00
    assert 62 * H + 1800 <= ends[2] <= 63 * H + 1800  # Wednesday 23:30 to Thursday 00:30
