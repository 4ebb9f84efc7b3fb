"""Shortest travel times (components/domain/travel.py): symmetric, recomputed around a blocked path, a map with
an unknown location refused."""

from __future__ import annotations

import pytest

from opportune.components.domain.building import find_map
from opportune.components.domain.travel import TravelMap
from opportune.components.errors import MapError
from opportune.components.verify.validator import travel_times
from opportune.schemas.map import Edge, Location, Map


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


def test_office_map_loads_and_travel_is_shortest() -> None:
    office: Map = find_map("office")
    d = travel_times(office)
    assert d("Home", "CoffeeMaker") == 180
    assert d("CoffeeMaker", "Office101") == 240
    assert d("Home", "Office203") == 480  # by the elevator, not the stairs (600)
    assert travel_times(office, [("Elevator2", "Elevator1")])("Home", "Office203") == 600
    assert travel_times(office, [("Kitchen", "Corridor1")])("Home", "CoffeeMaker") is None
    assert d("Home", "Nowhere") is None


def test_a_dense_map_gets_the_same_travel_times_as_dijkstra_gives():
    import random

    from opportune.components.domain.travel import _dijkstra, dense

    rng = random.Random(3)
    names = [f"C{k}" for k in range(30)]
    edges = [Edge(a=a, b=b, travel_s=rng.randint(1, 500)) for i, a in enumerate(names) for b in names[i + 1 :]
             if rng.random() < 0.8]  # fmt: skip
    edges.append(Edge(a="C0", b="C1", travel_s=1))  # a parallel edge: the fastest counts
    building = Map(name="dense", locations=[Location(name=x, kind="office", floor=1) for x in names], edges=edges)
    assert dense(len(names), len(edges))
    travel = TravelMap(building, [("C2", "C3")])
    adjacency: list[list[tuple[int, int]]] = [[] for _ in names]
    for e in edges:
        if {e.a, e.b} != {"C2", "C3"}:
            ia, ib = names.index(e.a), names.index(e.b)
            adjacency[ia].append((ib, e.travel_s))
            adjacency[ib].append((ia, e.travel_s))
    for i, a in enumerate(names):
        assert [travel.d(a, b) for b in names] == _dijkstra(adjacency, i)
    assert travel.d("C0", "C1") == 1
