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
    if errors:
        raise MapError(errors)
    travel = TravelMap(building)  # validates edges
    home = building.locations[0].name if building.locations else None
    unreachable = [n for n in travel.names if home is not None and travel.d(home, n) is None]
    if unreachable:
        raise MapError(
            Error(
                code="disconnected_map",
                detail=f"no path from {home} to {', '.join(unreachable)}",
                where=str(path),
            )
        )
    return building


def find_map(reference: str, relative_to: Path | None = None) -> Map:
    return load_map(resolve(reference, "maps", relative_to))
