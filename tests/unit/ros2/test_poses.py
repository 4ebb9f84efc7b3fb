"""The pose table of a map: read and checked like every data file."""

from __future__ import annotations

import math

import pytest

from opportune.components.domain.travel import TravelMap
from opportune.components.ros2.poses import PoseTableError, find_poses, load_poses


def write(tmp_path, body: str, name: str = "poses.toml"):
    path = tmp_path / name
    path.write_text(body)
    return path


def office_body(**changes: str) -> str:
    """The office table's text with some rows replaced (location -> its new inline table, or '' to drop it)."""
    from opportune.components.domain.files import builtin

    lines = []
    for line in builtin("poses/office.toml").read_text().splitlines():
        name = line.split("=", 1)[0].strip()
        if name in changes:
            if changes[name]:
                lines.append(f"{name} = {changes[name]}")
            continue
        lines.append(line)
    return "\n".join(lines) + "\n"


def test_the_office_table_has_every_location_and_the_maps_travel_times_at_half_a_metre_a_second(office):
    table = find_poses("office", office)
    assert set(table.poses) == {loc.name for loc in office.locations}
    assert table.frame == "map" and table.arrive_m == 1.0
    # every edge but the stairs is as long as half its travel time: the simulated robot at
    # 0.5 m/s takes the map's times
    for e in office.edges:
        a, b = table.of(e.a), table.of(e.b)
        length = math.hypot(a.x - b.x, a.y - b.y)
        if {e.a, e.b} == {"Corridor1", "Corridor2"}:
            assert length < e.travel_s * 0.5
        else:
            assert length == pytest.approx(e.travel_s * 0.5, abs=0.01), (e.a, e.b)
    assert TravelMap(office).path("Home", "Lab") == ["Home", "Corridor1", "Elevator1", "Elevator2", "Corridor2", "Lab"]


def test_a_location_without_a_pose_is_named(tmp_path, office):
    path = write(tmp_path, office_body(Lab="", Kitchen=""))
    with pytest.raises(PoseTableError) as err:
        load_poses(path, office)
    (e,) = err.value.errors
    assert e.code == "missing_pose" and "Kitchen" in e.detail and "Lab" in e.detail and e.where == f"{path}, poses"


def test_a_name_the_map_does_not_have_is_refused_with_its_place(tmp_path, office):
    path = write(tmp_path, office_body() + "Attic = { x = 500.0, y = 500.0 }\n")
    with pytest.raises(PoseTableError) as err:
        load_poses(path, office)
    assert [(e.code, e.where) for e in err.value.errors] == [("unknown_location", f"{path}, poses.Attic")]


@pytest.mark.parametrize(
    ("row", "field", "words"),
    [
        ("{ x = nan, y = 0.0 }", "x", "metres"),
        ("{ x = 0.0, y = inf }", "y", "metres"),
        ("{ x = 1e9, y = 0.0 }", "x", "at most"),
        ("{ x = 0.0, y = -60.0, yaw = 90.0 }", "yaw", "radians"),
    ],
)
def test_numbers_that_are_no_pose_are_refused(tmp_path, office, row, field, words):
    path = write(tmp_path, office_body(CoffeeMaker=row))
    with pytest.raises(PoseTableError) as err:
        load_poses(path, office)
    faults = [e for e in err.value.errors if e.where == f"{path}, poses.CoffeeMaker.{field}"]
    assert faults and faults[0].code == "invalid_field" and words in faults[0].detail


def test_two_locations_too_close_to_tell_apart_are_refused(tmp_path, office):
    path = write(tmp_path, office_body(Kitchen="{ x = 0.0, y = -59.0 }"))
    with pytest.raises(PoseTableError) as err:
        load_poses(path, office)
    (e,) = err.value.errors
    assert e.code == "poses_too_close" and "CoffeeMaker and Kitchen are 1.00 m apart" in e.detail


def test_a_table_of_another_map_a_typo_and_a_broken_file(tmp_path, office):
    other = write(tmp_path, office_body().replace('map = "office"', 'map = "hospital"'))
    with pytest.raises(PoseTableError) as err:
        load_poses(other, office)
    assert [e.code for e in err.value.errors] == ["mismatch"]
    typo = write(tmp_path, office_body().replace("arrive_m =", "arive_m ="), "typo.toml")
    with pytest.raises(PoseTableError) as err:
        load_poses(typo, office)
    assert err.value.errors[0].code == "invalid_field" and "arive_m" in err.value.errors[0].detail
    broken = write(tmp_path, "map = \n", "broken.toml")
    with pytest.raises(PoseTableError) as err:
        load_poses(broken, office)
    assert err.value.errors[0].code == "malformed_toml" and "line 1" in err.value.errors[0].where
    with pytest.raises(PoseTableError) as err:
        find_poses("hospital", office)
    assert err.value.errors[0].code == "unknown_builtin" and "office" in err.value.errors[0].detail


def test_the_nearest_location(office):
    table = find_poses("office", office)
    assert table.nearest(89.5, 29.0)[0] == "Corridor2"
    with pytest.raises(KeyError, match="Attic"):
        table.of("Attic")
