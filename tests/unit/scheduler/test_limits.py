"""The scheduler's caps (components/scheduler/limits.py, pure): what is over a cap, or cannot be set up within its
time limit, is refused at once naming the sizes and the limits; ordinary requests are taken on."""

from __future__ import annotations

import msgspec

from opportune.components.bench.limits_bench import grid, visits
from opportune.components.domain.building import find_map
from opportune.components.scheduler.limits import OFFLINE, SolveLimits, estimate, refusals, refused
from opportune.schemas.map import Map
from opportune.schemas.solve import CheckFailed, SolveOptions, SolveRequest, entries_of
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

OFFICE = find_map("office")


def request(building: Map, subtasks: list[Subtask], limit: float) -> SolveRequest:
    start = building.locations[0].name
    return SolveRequest(request_id="big", map=building, subtasks=subtasks, state=RobotState(location=start),
                        now_s=0, options=SolveOptions(time_limit_s=limit))  # fmt: skip


def test_a_map_of_ten_thousand_locations_is_refused_naming_its_size_and_the_cap():
    city = grid(100)
    big = request(city, visits(city, 200), 5)  # the issue's: 10,000 locations, 200 subtasks, 5 s
    errors = refusals(big, SolveLimits())
    assert [(e.code, e.where) for e in errors] == [("too_large", "map.locations")]
    assert "10000 locations" in errors[0].detail and "(2000)" in errors[0].detail
    assert [e.where for e in refusals(big, SolveLimits(max_edges=10_000))] == ["map.locations", "map.edges"]
    # with no cap on the map (the command line), the estimate still refuses it: minutes of setup
    setup, memory = refusals(big, OFFLINE)
    assert setup.where == "request" and "10000 locations" in setup.detail and "time limit of 5 s" in setup.detail
    assert "MB" in memory.detail and "3072 MB" in memory.detail
    reply = refused(big, errors)
    assert isinstance(reply, CheckFailed) and reply.request_id == "big" and not entries_of(reply)


def test_a_long_time_limit_or_a_large_pool_is_refused_with_the_deployments_caps():
    hour = request(OFFICE, visits(OFFICE, 2000), 3600)  # the issue's: 3600 s and 2000 subtasks
    errors = refusals(hour, SolveLimits(max_time_limit_s=30, max_subtasks=300))
    assert {e.where: e.code for e in errors} == {"options.time_limit_s": "too_large", "subtasks": "too_large"}
    assert "3600 s" in errors[0].detail and "(30 s)" in errors[0].detail
    assert "2000 subtasks" in errors[1].detail and "(300)" in errors[1].detail


def test_a_map_within_the_caps_whose_setup_cannot_fit_its_time_limit_is_refused():
    r = request(grid(45), visits(grid(45), 20), 1)  # 2025 locations: seconds of travel times
    e = estimate(r)
    assert e.travel_s > 1
    (error,) = refusals(r, SolveLimits(max_locations=5000))
    assert error.where == "request" and f"{e.locations} locations" in error.detail
    assert refusals(msgspec.structs.replace(r, options=SolveOptions(time_limit_s=60)), SolveLimits(max_locations=5000)) == []


def test_ordinary_requests_are_taken_on():
    assert refusals(request(OFFICE, visits(OFFICE, 30), 2), SolveLimits()) == []
    assert refusals(request(OFFICE, visits(OFFICE, 1000), 5), OFFLINE) == []  # the command line's large pool
