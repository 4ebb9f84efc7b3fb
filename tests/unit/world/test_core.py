"""The world's scenario player (components/world/core.py): a restarted world goes on from when it started."""

from __future__ import annotations

from opportune.components.world.core import ScenarioPlayer
from opportune.components.world.scenario import find_scenario


def test_a_restarted_world_goes_on_from_when_it_started():
    scenario = find_scenario("chaos")
    player = ScenarioPlayer(scenario)
    skipped = player.resume(1000.5)  # a new world process, started at mission time 1000.5
    assert skipped and all(e.at_s <= 1000.5 for e in skipped)
    assert [e.at_s for e in player.due(1100)] == [e.at_s for e in scenario.events if 1000.5 < e.at_s <= 1100]
    fresh = ScenarioPlayer(scenario)
    assert fresh.due(60)  # a first start plays from the beginning
    assert fresh.resume(1000) == []  # and a player under way is never moved on
