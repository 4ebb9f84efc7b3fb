"""World changes checked against the map (components/subtask/world.py): an unknown place is rejected and changes nothing."""

from __future__ import annotations

import json

import msgspec
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from opportune.components.bench.fuzz.payloads import WORLD_CHANGES
from opportune.components.domain.building import find_map
from opportune.components.subtask.robot import SimRobot
from opportune.components.subtask.world import world_errors
from opportune.schemas.codec import decode
from opportune.schemas.world import WorldChange

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


OFFICE = find_map("office")


LOCATIONS = [loc.name for loc in OFFICE.locations]


# -- the pure cores -----------------------------------------------------------
NAMES = st.sampled_from([*LOCATIONS, "Mars", "Alice", "Bob", "Zed", "HotCoffee", "Mail"])


@FAST
@given(data=st.data())
def test_a_world_change_naming_an_unknown_place_is_rejected_and_changes_nothing(data):
    example = data.draw(st.sampled_from(WORLD_CHANGES))
    raw = msgspec.to_builtins(example)
    for key in ("a", "b", "at", "location"):
        if key in raw:
            raw[key] = data.draw(NAMES)
    change = decode(json.dumps(raw).encode(), WorldChange)
    robot = SimRobot(OFFICE, "r", "Home")
    before = robot.state(0)
    errors = world_errors(change, OFFICE)
    named = {raw[k] for k in ("a", "b", "at", "location") if k in raw}
    assert bool(errors) == bool(named - set(LOCATIONS))
    if errors:
        assert all(e.code == "unknown_location" and e.where.startswith("$.") for e in errors)
    else:
        robot.apply(change, 0)
    if errors:
        assert robot.state(0) == before
