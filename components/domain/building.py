"""Loading a building map file (``deploy/maps/*.toml``)."""

from __future__ import annotations

from pathlib import Path

from opportune.components.errors import MapError
from opportune.schemas.common import Error
from opportune.schemas.map import Map

from .files import convert, read_toml, resolve
from .travel import TravelMap


def load_map(path: Path) -> Map:
    building = convert(read_toml(path, MapError), Map, str(path), MapError)
    known = {loc.name for loc in building.locations}
    errors = [
        Error(
            code="unknown_location",
            detail=f"{person} is placed at unknown location {where!r}",
            where=f"{path}, people.{person}",
        )
        for person, where in building.people.items()
        if where not in known
    ]
    errors += _conflicting_edges(building, str(path))
    if errors:
        raise MapError(errors)
    try:
        travel = TravelMap(building)  # validates edges
    except MapError as exc:  # its places are the map's own ("map office, edges[2]", numbered as the file's own fields are): say which file
        raise MapError([Error(code=e.code, detail=e.detail, where=f"{path}, {e.where}") for e in exc.errors]) from None
    home = building.locations[0].name if building.locations else None
    unreachable = [n for n in travel.names if home is not None and travel.d(home, n) is None]
    if unreachable:
        raise MapError(
            Error(
                code="disconnected_map",
                detail=f"no path from {home} to {', '.join(unreachable)}",
                where=f"{path}, edges",
            )
        )
    return building


def _conflicting_edges(building: Map, where: str) -> list[Error]:
    """One path given twice with different travel times: which one the robot
    takes would depend on the order of the file, so neither is taken."""
    first: dict[frozenset[str], int] = {}
    errors = []
    for k, edge in enumerate(building.edges):
        ends = frozenset((edge.a, edge.b))
        j = first.setdefault(ends, k)
        other = building.edges[j]
        if j != k and other.travel_s != edge.travel_s:
            errors.append(
                Error(
                    code="conflicting_edges",
                    detail=f"the path {other.a} - {other.b} is given twice, {other.travel_s} s and "
                    f"{edge.travel_s} s: keep one",
                    where=f"{where}, edges[{j}] and edges[{k}]",
                )
            )
    return errors


def find_map(reference: str, relative_to: Path | None = None) -> Map:
    return load_map(resolve(reference, "maps", relative_to))
