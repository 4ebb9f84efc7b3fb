"""The mission clock (components/runtime/clock.py)."""

from __future__ import annotations

import pytest

from opportune.components.runtime.clock import MissionClock, format_mission


def test_mission_time_runs_at_the_speed_factor():
    clock = MissionClock(epoch=1000.0, speed=60)
    assert clock.now(1000.0) == 0 and clock.now(1001.5) == 90 and clock.now(999.0) == 0
    assert clock.wall_of(120) == 1002.0 and clock.wall_delay(60) == 1.0
    assert format_mission(3725) == "1:02:05" and format_mission(65) == "1:05"
    with pytest.raises(ValueError):
        MissionClock(0, speed=0)
