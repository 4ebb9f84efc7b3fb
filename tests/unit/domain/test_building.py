"""The built-in maps and map files (components/domain/building.py): the office's rooms, and a map file's faults named."""

from __future__ import annotations

import pytest

from opportune.components.domain.building import load_map
from opportune.components.errors import MapError


def test_the_office_has_the_rooms_a_service_robot_needs(office):
    kinds = {loc.kind for loc in office.locations}
    assert 15 <= len(office.locations) <= 25
    assert {"dock", "appliance", "office", "kitchen", "lab", "mailroom", "elevator"} <= kinds


def test_an_edge_given_twice_with_different_times_is_refused_naming_both(tmp_path):
    building = tmp_path / "twice.toml"
    building.write_text(
        'name = "twice"\n'
        '[[locations]]\nname = "A"\n[[locations]]\nname = "B"\n[[locations]]\nname = "C"\n'
        '[[edges]]\na = "A"\nb = "B"\ntravel_s = 10\n'
        '[[edges]]\na = "B"\nb = "C"\ntravel_s = 10\n'
        '[[edges]]\na = "B"\nb = "A"\ntravel_s = 90\n'
    )
    with pytest.raises(MapError) as caught:
        load_map(building)
    (error,) = caught.value.errors
    assert error.code == "conflicting_edges"
    assert "edges[0]" in error.where and "edges[2]" in error.where
    assert "10" in error.detail and "90" in error.detail


def test_an_edge_or_a_location_at_fault_is_numbered_as_the_files_own_fields(tmp_path):
    """``edges[1]``, zero-based, as a field's fault is (``edges[1].travel_s``): it was "edge 2" for the
    same edge; a location given twice says which entry and where it was first."""
    building = tmp_path / "faults.toml"
    building.write_text(
        'name = "faults"\n'
        '[[locations]]\nname = "A"\n[[locations]]\nname = "B"\n[[locations]]\nname = "A"\n'
        '[[edges]]\na = "A"\nb = "B"\ntravel_s = 10\n'
        '[[edges]]\na = "B"\nb = "Q"\ntravel_s = 10\n'
    )
    with pytest.raises(MapError) as caught:
        load_map(building)
    found = {e.code: e for e in caught.value.errors}
    assert found["duplicate_location"].where.endswith("locations[2]"), found
    assert "first as locations[0]" in found["duplicate_location"].detail
    assert found["unknown_location"].where.endswith("edges[1]") and "'Q'" in found["unknown_location"].detail
