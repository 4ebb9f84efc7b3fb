"""Checking a world change against the map before the simulated robot applies it.

A change that names a place the map does not have (a path between unknown
locations, a VIP or a person seen somewhere that does not exist) would put a
state the task layer cannot use into the robot's reports; it is refused with
every fault named, and the robot's state stays as it was.
"""

from __future__ import annotations

from opportune.schemas.common import Error
from opportune.schemas.map import Map
from opportune.schemas.world import BlockPath, PersonSeen, UnblockPath, VipArrives, WorldChange


def world_errors(change: WorldChange, building: Map) -> list[Error]:
    """Every location ``change`` names that is not in ``building`` (empty: apply it)."""
    known = {loc.name for loc in building.locations}
    named: list[tuple[str, str]] = []
    match change:
        case BlockPath(a=a, b=b) | UnblockPath(a=a, b=b):
            named = [("a", a), ("b", b)]
        case VipArrives(at=at):
            named = [("at", at)]
        case PersonSeen(location=loc):
            named = [("location", loc)]
    return [
        Error(
            code="unknown_location",
            detail=f"unknown location {value!r} in map {building.name}",
            where=f"$.{field}",
        )
        for field, value in named
        if value not in known
    ]
