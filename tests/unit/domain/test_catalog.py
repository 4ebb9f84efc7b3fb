"""The catalog (components/domain/catalog.py): the CoBot tasks and a VIP, each decomposed as on the slides,
soft windows by type and by request."""

from __future__ import annotations

import msgspec
import pytest

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.errors import CatalogError, InputError
from opportune.schemas.task import TaskRequest


@pytest.fixture
def office():
    return find_map("office")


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
    [error] = info.value.errors
    assert error.code == "unknown_person" and error.where.endswith("params.to")
    # the place is the parameter left to its default: the detail says which given one it came from, and the way out
    assert "'Zed' (parameter 'person')" in error.detail and "'to' defaults to {person.office}, give it" in error.detail


def test_the_catalog_makes_a_type_soft_and_a_request_may_override_it(office):
    catalog = find_catalog()
    params = {"object": "Parcel", "from": "Lobby", "to": "Lab"}
    parcel = TaskRequest(type="DeliverParcel", owner="Alice", latest_end_s=900, params=params)
    subs = catalog.decompose(parcel, "p", office)
    assert {(s.late_cost_per_min, s.latest_end_hard_s) for s in subs} == {(3, 900 + 3600)}
    dearer = msgspec.structs.replace(parcel, late_cost_per_min=7, latest_end_hard_s=1200)
    assert {(s.late_cost_per_min, s.latest_end_hard_s) for s in catalog.decompose(dearer, "p", office)} == {
        (7, 1200)
    }
    goto = TaskRequest(type="GoTo", owner="Alice", latest_end_s=900, params={"room": "Lab"})
    assert catalog.decompose(goto, "g", office)[0].late_cost_per_min is None  # hard unless asked
    with pytest.raises(InputError) as caught:
        catalog.decompose(msgspec.structs.replace(goto, latest_end_hard_s=1200), "g", office)
    assert caught.value.errors[0].code == "hard_end_without_soft_window"
    with pytest.raises(InputError) as caught:
        catalog.decompose(msgspec.structs.replace(dearer, latest_end_hard_s=600), "p", office)
    assert caught.value.errors[0].code == "hard_end_before_latest_end"


def test_a_requests_service_window_goes_to_the_subtask_that_serves(office):
    """The hand-over of a drink (the type's last subtask) and an escort's meeting (marked
    ``serves``) get the request's window on the service start; the other subtask keeps none."""
    drink = TaskRequest(type="DeliverDrink", owner="Alice", latest_end_s=3000, params={"person": "Alice"},
                        earliest_service_s=1200, latest_service_s=1800)  # fmt: skip
    make, deliver = find_catalog().decompose(drink, "c", office)
    assert (make.earliest_service_s, make.latest_service_s) == (None, None)
    assert (deliver.earliest_service_s, deliver.latest_service_s) == (1200, 1800)
    visitor = TaskRequest(type="Escort", owner="Heidi", latest_end_s=3000, earliest_service_s=600,
                          params={"person": "Bob", "from": "Lobby", "to": "Lab"})  # fmt: skip
    meet, walk = find_catalog().decompose(visitor, "e", office)
    assert (meet.earliest_service_s, meet.latest_service_s, walk.earliest_service_s) == (600, None, None)


@pytest.mark.parametrize(
    ("window", "code"),
    [({"earliest_service_s": 900, "latest_service_s": 800}, "reversed_service_window"),
     ({"earliest_start_s": 500, "latest_service_s": 400}, "service_before_window")],
)  # fmt: skip
def test_a_service_window_that_is_none_is_refused_naming_the_field(office, window, code):
    req = TaskRequest(type="GoTo", owner="Ann", latest_end_s=3000, params={"room": "Lab"}, **window)
    with pytest.raises(CatalogError) as exc:
        find_catalog().decompose(req, "g", office)
    (error,) = exc.value.errors
    assert (error.code, error.where) == (code, "request.latest_service_s")


def test_a_type_with_two_serving_subtasks_is_refused():
    from opportune.components.domain.catalog import Catalog, SubtaskTemplate, TaskType

    one = SubtaskTemplate(name="a", type="Visit", start="Lab", end="Lab", operation_s=10, serves=True)
    two = SubtaskTemplate(name="b", type="Visit", start="Lab", end="Lab", operation_s=10, serves=True)
    with pytest.raises(CatalogError) as exc:
        Catalog({"Twice": TaskType(description="twice", priority=1, subtasks=[one, two])}, source="test")
    assert [e.where for e in exc.value.errors] == ["test, Twice.subtasks[1].serves"]
