"""The user layer's core (components/user/core.py): any request answered with a task or errors; rejections name
the fault and reach no other layer; a drink that can never arrive hot refused with the numbers."""

from __future__ import annotations

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.user.core import Faults, UserLayer, checked_task
from opportune.schemas.common import Error
from opportune.schemas.requests import Rejected
from opportune.schemas.task import Task, TaskRequest
from tests.unit.cores import COFFEE

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


OFFICE = find_map("office")


LOCATIONS = [loc.name for loc in OFFICE.locations]


# -- the pure cores -----------------------------------------------------------
NAMES = st.sampled_from([*LOCATIONS, "Mars", "Alice", "Bob", "Zed", "HotCoffee", "Mail"])


TYPES = st.sampled_from([*find_catalog("default").types, "Teleport"])


SECONDS = st.integers(min_value=0, max_value=315_360_000)


@st.composite
def task_requests(draw: st.DrawFn) -> TaskRequest:
    params = draw(st.dictionaries(st.sampled_from(["person", "room", "object", "from", "to", "at", "drink", "maker", "bogus"]), NAMES, max_size=4))  # fmt: skip
    return TaskRequest(
        type=draw(TYPES),
        owner=draw(NAMES),
        earliest_start_s=draw(SECONDS),
        latest_end_s=draw(SECONDS),
        priority=draw(st.none() | st.integers(min_value=1, max_value=1000)),
        params=params,
    )


@FAST
@given(request=task_requests(), now=SECONDS)
def test_the_user_core_answers_any_request_with_a_task_or_errors(request, now):
    layer = UserLayer(find_catalog("default"), OFFICE)
    task_id, result = layer.new_task(request, now)
    if isinstance(result, Faults):
        assert result and all(isinstance(e, Error) and e.where for e in result)
    else:
        assert isinstance(result, Task) and result.subtasks
        assert request.earliest_start_s < request.latest_end_s and request.latest_end_s > now


# -- refused at submission -----------------------------------------------------------------
@pytest.mark.parametrize(("person", "need"), [("Grace", 540), ("Dave", 480), ("Frank", 600)])
def test_a_drink_that_can_never_reach_its_person_hot_is_refused_with_the_numbers(person, need):
    request = TaskRequest(type="DeliverDrink", owner=person, latest_end_s=3600, params={"person": person})
    errors = checked_task(find_catalog(), OFFICE, request, "t1", 0)
    assert isinstance(errors, Faults)
    (error,) = errors
    assert error.code == "cooldown_too_short" and error.where.endswith("(t1.deliver).cooldown_s")
    assert "within 360 s" in error.detail and f"= {need} s" in error.detail and "CoffeeMaker" in error.detail
    # the user layer says so at once, and so does a fleet
    tid, made = UserLayer(find_catalog(), OFFICE).new_task(request, 0)
    assert isinstance(made, Faults) and made[0].code == "cooldown_too_short"
    assert isinstance(checked_task(find_catalog(), OFFICE, msgspec.structs.replace(request, type="DeliverThermos"),
                                   "t2", 0), Task)  # fmt: skip  # 15 minutes is enough


def test_a_window_too_small_for_the_whole_chain_is_refused():
    request = TaskRequest(type="DeliverDrink", owner="Bob", earliest_start_s=100, latest_end_s=700,
                          params={"person": "Bob"})  # fmt: skip
    errors = checked_task(find_catalog(), OFFICE, request, "t1", 0)
    assert isinstance(errors, Faults) and [e.code for e in errors] == ["window_too_small"]
    assert "needs 660 s from mission 1:40" in errors[0].detail and "mission 12:40" in errors[0].detail  # 100 + 660 s
    # the same drink with room for its chain (make 300 + travel 300 + hand-over 60) is accepted
    assert isinstance(checked_task(find_catalog(), OFFICE, msgspec.structs.replace(request, latest_end_s=760),
                                   "t1", 0), Task)  # fmt: skip


def test_a_rejected_request_says_why_and_reaches_no_layer(world):
    reply = world.submit(
        TaskRequest(type="DeliverDrink", owner="Zed", latest_end_s=900, params={"person": "Zed"})
    )
    assert isinstance(reply, Rejected)
    assert reply.errors[0].code == "unknown_person"
    assert world.task.pool.kept.tasks == {}


@pytest.mark.parametrize(
    ("request_", "code"),
    [
        (TaskRequest(type="Teleport", owner="A", latest_end_s=60), "unknown_task_type"),
        (TaskRequest(type="GoTo", owner="A", latest_end_s=600, params={"room": "Mars"}), "unknown_location"),
        (TaskRequest(type="GoTo", owner="A", latest_end_s=600), "missing_parameter"),
    ],
)
def test_user_layer_rejections_name_the_fault(office, request_, code):
    _, errors = UserLayer(find_catalog(), office).new_task(request_, 0)
    assert isinstance(errors, Faults) and errors[0].code == code and errors[0].where.startswith("request")


def test_a_window_already_over_is_rejected(office):
    _, errors = UserLayer(find_catalog(), office).new_task(TaskRequest(type="GoTo", owner="A", latest_end_s=60, params={"room": "Lab"}), 100)  # fmt: skip
    assert isinstance(errors, Faults) and errors[0].code == "window_over"


def test_cancel_of_an_unknown_or_finished_task_is_rejected(world):
    assert world.task.cancel("nope", "", 0).errors[0].code == "unknown_task"
    world.submit(COFFEE)
    world.run(1000)
    assert world.task.cancel("t1-DeliverDrink", "", world.now).errors[0].code == "task_over"
