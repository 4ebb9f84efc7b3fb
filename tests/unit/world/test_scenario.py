"""Scenario files (components/world/scenario.py): the demo scenario and its player; one action per event."""

from __future__ import annotations

import pytest

from opportune.components.errors import InputError
from opportune.components.world.core import ScenarioPlayer
from opportune.components.world.scenario import Cancellation, Change, Submission, find_scenario, load_scenario


def test_the_demo_scenario_and_its_player():
    scenario = find_scenario("demo")
    first = scenario.events[0]
    assert scenario.requests == 7 and isinstance(first, Submission) and first.request.type == "DeliverDrink"
    kinds = {type(e) for e in scenario.events}
    assert kinds == {Submission, Cancellation, Change}
    player = ScenarioPlayer(scenario)
    assert [e.at_s for e in player.due(60)] == [0, 60]
    assert player.due(60) == []  # each event once
    player.due(10_000)
    assert player.finished


def test_a_scenario_event_has_exactly_one_action(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[[events]]\nat_s = 5\nvip = { person = "V" }\nblock = { a = "A", b = "B" }\n'
                 '[[events]]\nat_s = 9\ncancel = { name = "ghost" }\n')  # fmt: skip
    with pytest.raises(InputError) as exc:
        load_scenario(f)
    codes = [e.code for e in exc.value.errors]
    assert codes == ["one_action", "unknown_name"] and "events[0]" in exc.value.errors[0].where
