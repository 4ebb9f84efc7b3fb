"""The map's layout (components/domain/layout.py): a picture for a map that has no coordinates."""

from __future__ import annotations

import itertools
import math

from opportune.components.domain.building import find_map
from opportune.components.domain.layout import GAP, Layout, Place, layout
from opportune.components.domain.travel import TravelMap
from opportune.schemas.map import Edge, Location, Map


def _rank(values: list[float]) -> list[int]:
    order = sorted(range(len(values)), key=lambda i: values[i])
    ranks = [0] * len(values)
    for k, i in enumerate(order):
        ranks[i] = k
    return ranks


def _spearman(a: list[float], b: list[float]) -> float:
    ra, rb = _rank(a), _rank(b)
    mean = (len(a) - 1) / 2
    return sum((x - mean) * (y - mean) for x, y in zip(ra, rb, strict=True)) / sum((x - mean) ** 2 for x in ra)


def _by_floor(picture: Layout) -> dict[int, list[Place]]:
    return {f: [p for p in picture.places if p.floor == f] for f in picture.floors}


def test_every_location_is_placed_once_inside_its_floors_box() -> None:
    office = find_map("office")
    picture = layout(office)
    assert [p.name for p in picture.places] == [loc.name for loc in office.locations]
    assert picture.floors == [1, 2] and picture.width == 2 + GAP
    for k, (floor, places) in enumerate(_by_floor(picture).items()):
        assert {p.floor for p in places} == {floor}
        left = k * (1 + GAP)
        for p in places:
            assert left + 0.08 - 1e-9 <= p.x <= left + 0.92 + 1e-9, p
            assert 0.08 - 1e-9 <= p.y <= 0.92 + 1e-9, p
    assert picture.people == office.people


def test_distances_follow_the_travel_times() -> None:
    office = find_map("office")
    travel = TravelMap(office)
    for places in _by_floor(layout(office)).values():
        pairs = list(itertools.combinations(places, 2))
        times = [float(travel.d(a.name, b.name) or 0) for a, b in pairs]
        drawn = [math.hypot(a.x - b.x, a.y - b.y) for a, b in pairs]
        # what is far to travel is drawn far, in rank (0.87 on both floors of the office)
        assert _spearman(times, drawn) > 0.8
        # and no two places on top of each other
        assert min(drawn) > 0.02


def test_the_passages_are_the_maps_edges_the_lifts_marked() -> None:
    office = find_map("office")
    picture = layout(office)
    assert [(p.a, p.b, p.travel_s) for p in picture.passages] == [(e.a, e.b, e.travel_s) for e in office.edges]
    floor = {loc.name: loc.floor for loc in office.locations}
    assert {(p.a, p.b) for p in picture.passages if p.between_floors} == {
        (e.a, e.b) for e in office.edges if floor[e.a] != floor[e.b]
    }
    assert sum(p.between_floors for p in picture.passages) == 2  # the elevator and the stairs


def test_the_same_map_always_gets_the_same_picture() -> None:
    assert layout(find_map("office")) == layout(find_map("office"))


def test_a_lone_location_sits_in_the_middle_and_places_joined_only_through_another_floor_stay_apart() -> None:
    building = Map(
        name="small",
        locations=[Location(name="A", floor=0), Location(name="B", floor=1), Location(name="C", floor=1),
                   Location(name="D", floor=1)],
        # B and D meet only through A, downstairs: drawn apart by the travel time through it
        edges=[Edge(a="A", b="B", travel_s=30), Edge(a="A", b="D", travel_s=30), Edge(a="B", b="C", travel_s=10)],
    )  # fmt: skip
    picture = layout(building)
    at = {p.name: p for p in picture.places}
    assert (at["A"].x, at["A"].y) == (0.5, 0.5)
    upstairs = [at["B"], at["C"], at["D"]]
    assert all(1 + GAP <= p.x <= 2 + GAP for p in upstairs)
    assert min(math.hypot(a.x - b.x, a.y - b.y) for a, b in itertools.combinations(upstairs, 2)) > 0.05
