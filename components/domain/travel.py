"""Travel times ``d(a, b)``: shortest paths over the building's edges.

Blocking a path changes ``d``; :meth:`TravelMap.with_blocked` returns a new
map with those edges removed and every shortest time recomputed.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable

import numpy as np  # highspy's own dependency, so always there; imported here, not in a solve (0.1-0.8 s)

from opportune.components.errors import MapError
from opportune.schemas.common import Error
from opportune.schemas.map import Map

UNREACHABLE = None


class TravelMap:
    """All-pairs shortest travel times of a :class:`Map`, in seconds."""

    def __init__(self, building: Map, blocked: Iterable[tuple[str, str]] = ()) -> None:
        self.map = building
        self.names: list[str] = [loc.name for loc in building.locations]
        self.index: dict[str, int] = {}
        errors: list[Error] = []
        for i, name in enumerate(self.names):
            if name in self.index:
                errors.append(
                    Error(
                        code="duplicate_location",
                        detail=f"location {name!r} is defined twice (first as locations[{self.index[name]}])",
                        where=f"map {building.name}, locations[{i}]",
                    )
                )
            self.index[name] = i
        self.blocked = frozenset(frozenset(p) for p in blocked)
        adjacency: list[list[tuple[int, int]]] = [[] for _ in self.names]
        for k, edge in enumerate(building.edges):
            for end in (edge.a, edge.b):
                if end not in self.index:
                    errors.append(
                        Error(
                            code="unknown_location",
                            detail=f"edge {edge.a} - {edge.b} names unknown location {end!r}",
                            where=f"map {building.name}, edges[{k}]",
                        )
                    )
            if edge.a == edge.b:
                errors.append(
                    Error(
                        code="self_edge",
                        detail=f"edge from {edge.a!r} to itself",
                        where=f"map {building.name}, edges[{k}]",
                    )
                )
            if errors or (self.blocked and frozenset((edge.a, edge.b)) in self.blocked):
                continue
            a, b = self.index[edge.a], self.index[edge.b]
            adjacency[a].append((b, edge.travel_s))
            adjacency[b].append((a, edge.travel_s))
        for path in self.blocked:
            for end in path:
                if end not in self.index:
                    errors.append(
                        Error(
                            code="unknown_location",
                            detail=f"blocked path names unknown location {end!r}",
                            where="blocked paths",
                        )
                    )
        if errors:
            raise MapError(errors)
        if dense(len(self.names), sum(len(a) for a in adjacency) // 2):
            self._d = _floyd_warshall(adjacency)
        else:
            self._d = [_dijkstra(adjacency, s) for s in range(len(self.names))]

    def row(self, a: str) -> list[int | None]:
        """Shortest travel times from ``a`` to every location, by index (``self.index``)."""
        return self._d[self.index[a]]

    def d(self, a: str, b: str) -> int | None:
        """Shortest travel time from ``a`` to ``b`` in seconds, ``None`` if unreachable."""
        return self._d[self.index[a]][self.index[b]]

    def knows(self, name: str) -> bool:
        return name in self.index

    def path(self, start: str, to: str) -> list[str] | None:
        """A shortest open path from ``start`` to ``to`` (both included), None if none.

        Read off the shortest times: at each location the neighbour on a
        shortest way on, ties broken by name, so the same map gives the same
        path (the navigation layers drive it edge by edge)."""
        if self.d(start, to) is None:
            return None
        path = [start]
        while path[-1] != to:
            u = path[-1]
            total = self.d(u, to)
            assert total is not None
            steps = sorted(
                v
                for e in self.map.edges
                if u in (e.a, e.b) and frozenset((e.a, e.b)) not in self.blocked
                for v in [e.b if e.a == u else e.a]
                if (rest := self.d(v, to)) is not None and e.travel_s + rest == total
            )
            path.append(steps[0])
        return path

    def with_blocked(self, blocked: Iterable[tuple[str, str]]) -> TravelMap:
        return TravelMap(self.map, set(self.blocked_pairs()) | {(a, b) for a, b in blocked})

    def blocked_pairs(self) -> list[tuple[str, str]]:
        return [tuple(sorted(p)) for p in self.blocked]  # type: ignore[misc]


def dense(locations: int, edges: int) -> bool:
    """Whether the map is dense enough that Floyd-Warshall in numpy (``L^3``
    additions, about a nanosecond each) beats Dijkstra in Python from every
    location (about ``L * 2E`` relaxations of half a microsecond): a map of
    customers all joined to each other (a TSPTW instance: 201 locations, 20100
    edges, 3.2 s by Dijkstra) rather than a building's corridors."""
    return locations * locations <= 400 * edges


def _floyd_warshall(adjacency: list[list[tuple[int, int]]]) -> list[list[int | None]]:
    n = len(adjacency)
    d = np.full((n, n), np.inf)
    np.fill_diagonal(d, 0.0)
    for u, out in enumerate(adjacency):
        for v, w in out:
            if w < d[u, v]:  # parallel edges: the fastest one counts
                d[u, v] = w
    for k in range(n):
        np.minimum(d, d[:, k, None] + d[None, k, :], out=d)
    # whole seconds far below 2**53: the sums of floats are exact
    return [[None if x == np.inf else int(x) for x in row] for row in d.tolist()]


def _dijkstra(adjacency: list[list[tuple[int, int]]], source: int) -> list[int | None]:
    dist: list[int | None] = [None] * len(adjacency)
    dist[source] = 0
    heap = [(0, source)]
    while heap:
        du, u = heapq.heappop(heap)
        if du != dist[u]:
            continue
        for v, w in adjacency[u]:
            dv = dist[v]
            if dv is None or du + w < dv:
                dist[v] = du + w
                heapq.heappush(heap, (du + w, v))
    return dist
