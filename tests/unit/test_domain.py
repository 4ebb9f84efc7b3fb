"""The office map, shortest travel times, and the catalog's decompositions."""

from __future__ import annotations

import pytest

from opportune.components.domain.catalog import find_catalog
from opportune.components.domain.travel import TravelMap
from opportune.components.errors import CatalogError, MapError
from opportune.schemas.map import Edge, Location, Map
from opportune.schemas.task import TaskRequest


def test_the_office_has_the_rooms_a_service_robot_needs(office):
    kinds = {loc.kind for loc in office.locations}
    assert 15 <= len(office.locations) <= 25
    assert {"dock", "appliance", "office", "kitchen", "lab", "mailroom", "elevator"} <= kinds


def test_travel_is_the_shortest_path_and_symmetric(office):
    t = TravelMap(office)
    assert t.d("Home", "Home") == 0
    assert t.d("Home", "CoffeeMaker") == 180  # Home - Corridor1 - Kitchen - CoffeeMaker
    assert t.d("Office101", "Office103") == 120  # through Office102, not the corridor (360)
    for a in t.names:
        for b in t.names:
            assert t.d(a, b) == t.d(b, a)


def test_a_blocked_path_is_recomputed(office):
    t = TravelMap(office)
    assert t.d("Home", "Lab") == 420
    blocked = t.with_blocked([("Elevator1", "Elevator2")])
    assert blocked.d("Home", "Lab") == 60 + 360 + 120  # the stairs
    both = blocked.with_blocked([("Corridor1", "Corridor2")])
    assert both.d("Home", "Lab") is None  # the upper floor is cut off
    assert t.d("Home", "Lab") == 420  # the original is unchanged


def test_a_map_with_an_unknown_location_is_refused():
    bad = Map(name="m", locations=[Location(name="A")], edges=[Edge(a="A", b="B", travel_s=5)])
    with pytest.raises(MapError) as info:
        TravelMap(bad)
    assert info.value.errors[0].code == "unknown_location"


def test_the_catalog_holds_the_cobot_tasks_and_a_vip():
    assert {"GoTo", "DeliverMessage", "Escort", "Transport", "DeliverDrink", "AttendVIP"} <= set(
        find_catalog().types
    )


def test_the_hot_drink_decomposes_as_on_the_slides(office):
    req = TaskRequest(
        type="DeliverDrink", owner="Alice", latest_end_s=900, priority=10, params={"person": "Alice"}
    )
    make, deliver = find_catalog().decompose(req, "c", office)
    assert (make.type, make.start_location, make.operation_s, make.object) == (
        "MakeHotDrink",
        "CoffeeMaker",
        300,
        "HotCoffee",
    )
    assert (deliver.depends_on, deliver.cooldown_s, deliver.start_location) == ("c.make", 360, "Office101")
    assert (make.earliest_start_s, make.latest_end_s, deliver.latest_end_s) == (0, 900, 900)
    assert "vip" in make.opportunities and "object:HotCoffee" in deliver.failures
    assert make.priority == deliver.priority == 10


def test_transport_is_pick_up_then_drop(office):
    req = TaskRequest(
        type="Transport",
        owner="Dave",
        latest_end_s=900,
        params={"object": "Mail", "from": "MailRoom", "to": "Lab"},
    )
    pick, drop = find_catalog().decompose(req, "m", office)
    assert (pick.type, drop.type, drop.depends_on) == ("PickUp", "DropOff", "m.pick")
    assert pick.priority == 3  # the catalog's default


def test_escort_walks_from_one_room_to_another(office):
    req = TaskRequest(
        type="Escort", owner="Heidi", latest_end_s=900, params={"person": "Bob", "from": "Lobby", "to": "Lab"}
    )
    meet, walk = find_catalog().decompose(req, "e", office)
    assert (walk.start_location, walk.end_location) == ("Lobby", "Lab")


def test_a_person_without_an_office_is_named(office):
    req = TaskRequest(type="DeliverMessage", owner="Alice", latest_end_s=900, params={"person": "Zed"})
    with pytest.raises(CatalogError) as info:
        find_catalog().decompose(req, "x", office)
    assert info.value.errors[0].code == "unknown_person"
