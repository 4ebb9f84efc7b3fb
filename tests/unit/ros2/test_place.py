"""A robot's pose generalized to "at X" or "between X and Y, fraction f"."""

from __future__ import annotations

import pytest

from opportune.components.ros2.place import NOT_YET, Place, Progress, place_of, project
from opportune.components.ros2.poses import find_poses


def assert_place(got: Place, from_location: str, to_location: str, fraction: float, off_m: float) -> None:
    """The place, its distance off the edge to within float error."""
    assert (got.from_location, got.to_location, got.fraction) == (from_location, to_location, fraction), got
    assert got.off_m == pytest.approx(off_m), got


@pytest.fixture(scope="module")
def table(office):
    return find_poses("office", office)


def test_a_pose_is_projected_onto_an_edge(table):
    # Home (-30, 0) -> Corridor1 (0, 0): a third of the way, 2 m off the line
    t, off = project(table, "Home", "Corridor1", -20.0, 2.0)
    assert t == pytest.approx(1 / 3) and off == pytest.approx(2.0)
    assert project(table, "Home", "Corridor1", -40.0, 0.0) == (0.0, pytest.approx(10.0))  # clamped


def test_along_a_route_the_robot_passes_locations_and_never_goes_back(table):
    p = Progress(table, ["Home", "Corridor1", "Elevator1", "Elevator2"])
    assert_place(p.place(-15.0, 0.3), "Home", "Corridor1", 0.5, 0.3)
    # at Corridor1 the next edge is as near: passed
    assert (p.place(0.0, 0.0).from_location, p.leg) == ("Corridor1", 1)
    assert p.place(15.0, 0.0).fraction == 0.5
    # a pose back towards Home (noise, a detour) stays on the edge under way
    assert_place(p.place(-5.0, 0.0), "Corridor1", "Elevator1", 0.0, 5.0)
    # the end of an edge is not reached until Nav2 or the next edge says so
    assert_place(p.place(29.98, 0.0), "Corridor1", "Elevator1", NOT_YET, 0.0)
    assert p.place(30.0, 0.0).from_location == "Elevator1"  # there: the next edge is as near
    assert p.reach("Elevator2") and p.reached and p.here == "Elevator2"
    assert_place(p.place(60.0, 0.0), "Elevator2", "Elevator2", 0.0, 30.0)
    assert not p.reach("Home")


def test_with_no_lookahead_only_the_edge_under_way_counts(table):
    p = Progress(table, ["Home", "Corridor1", "Elevator1"], lookahead=0)
    assert_place(p.place(15.0, 0.0), "Home", "Corridor1", NOT_YET, 15.0)
    assert p.reach("Corridor1") and p.place(15.0, 0.0).fraction == 0.5


def test_a_route_names_only_locations_with_poses(table):
    with pytest.raises(KeyError, match="Attic"):
        Progress(table, ["Home", "Attic"])
    with pytest.raises(ValueError):
        Progress(table, [])


def test_standing_still_the_robot_is_at_a_location_or_on_the_nearest_edge(table):
    assert place_of(table, 89.6, 30.5).at == "Corridor2"
    between = place_of(table, 66.0, 0.4)  # on the elevator's edge, nearer Elevator2
    assert (between.from_location, between.to_location, between.fraction) == ("Elevator2", "Elevator1", 0.4)
    nearer_start = place_of(table, 40.0, 0.0)
    assert (nearer_start.from_location, nearer_start.fraction) == ("Elevator1", pytest.approx(1 / 6, abs=1e-4))
