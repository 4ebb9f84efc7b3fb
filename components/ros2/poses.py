"""The pose table of a map: where each of its locations is on the robot's Nav2 map.

A file of the map (``deploy/poses/office.toml`` for the built-in office)::

    map = "office"        # the map whose locations these are
    frame = "map"         # the frame of the poses (Nav2's global frame)
    arrive_m = 1.0        # the robot is "at" a location within this distance of its pose

    [poses]
    Home = { x = -30.0, y = 0.0, yaw = 0.0 }   # metres, metres, radians

It is read with the care of every data file (``domain/files.py``) and checked
against its map before anything starts: every location of the map has a
pose and no other name does, every number is finite (a yaw in radians, so
within one turn either way), and no two locations are closer than twice
``arrive_m``, so "at X" always names one location.  Each fault is an error
that names the file and the place.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import msgspec

from opportune.components.domain.files import convert, read_toml, resolve
from opportune.components.errors import InputError
from opportune.schemas.common import Error, Name
from opportune.schemas.map import Map

# Far beyond any building (a campus is a few km across): a number past this is a typo.
MAX_COORDINATE_M = 100_000.0


class PoseTableError(InputError):
    """A pose table that does not read, or does not fit its map."""


class MapPose(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A pose on the robot's map: metres, and the heading in radians (counter-clockwise from x)."""

    x: float
    y: float
    yaw: float = 0.0


class PoseFile(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    map: Name
    frame: Annotated[str, msgspec.Meta(min_length=1, max_length=256)] = "map"
    arrive_m: Annotated[float, msgspec.Meta(gt=0, le=100)] = 1.0
    poses: dict[Name, MapPose] = {}


@dataclass(frozen=True)
class PoseTable:
    """The checked table: every location of ``building`` and its pose."""

    building: Map
    poses: Mapping[str, MapPose]
    frame: str = "map"
    arrive_m: float = 1.0
    source: str = ""

    def of(self, location: str) -> MapPose:
        try:
            return self.poses[location]
        except KeyError:
            raise KeyError(f"location {location!r} has no pose in {self.source or 'the pose table'}") from None

    def distance(self, location: str, x: float, y: float) -> float:
        p = self.of(location)
        return math.hypot(x - p.x, y - p.y)

    def nearest(self, x: float, y: float) -> tuple[str, float]:
        """The location whose pose is nearest to (x, y), and how far it is."""
        return min(((name, self.distance(name, x, y)) for name in self.poses), key=lambda nd: (nd[1], nd[0]))


def table_errors(file: PoseFile, building: Map, where: str) -> list[Error]:
    """Everything that keeps ``file`` from being the pose table of ``building``."""
    errors: list[Error] = []
    if file.map != building.name:
        errors.append(Error(code="mismatch", detail=f"the table is for map {file.map!r}, not {building.name!r}",
                            where=f"{where}, map"))  # fmt: skip
    names = [loc.name for loc in building.locations]
    missing = [n for n in names if n not in file.poses]
    if missing:
        errors.append(Error(code="missing_pose", detail=f"no pose for {', '.join(missing)} of map {building.name}",
                            where=f"{where}, poses"))  # fmt: skip
    for name, pose in file.poses.items():
        place = f"{where}, poses.{name}"
        if name not in names:
            errors.append(Error(code="unknown_location", detail=f"{name!r} is not a location of map {building.name}",
                                where=place))  # fmt: skip
        for field, value, bound in (("x", pose.x, MAX_COORDINATE_M), ("y", pose.y, MAX_COORDINATE_M),
                                    ("yaw", pose.yaw, 2 * math.pi)):  # fmt: skip
            if not math.isfinite(value) or abs(value) > bound:
                unit = "radians, within one turn either way" if field == "yaw" else f"metres, at most {bound:g}"
                errors.append(Error(code="invalid_field", detail=f"{field} = {value!r}: expected {unit}",
                                    where=f"{place}.{field}"))  # fmt: skip
    errors += _too_close(file, where)
    return errors


def _too_close(file: PoseFile, where: str) -> list[Error]:
    """Two locations nearer than twice ``arrive_m``: "at X" would not say which."""
    errors = []
    items = sorted((n, p) for n, p in file.poses.items() if math.isfinite(p.x) and math.isfinite(p.y))
    for k, (a, pa) in enumerate(items):
        for b, pb in items[k + 1 :]:
            gap = math.hypot(pa.x - pb.x, pa.y - pb.y)
            if gap < 2 * file.arrive_m:
                detail = (f"{a} and {b} are {gap:.2f} m apart, under twice arrive_m ({2 * file.arrive_m:g} m): "
                          "the robot at one would be at both")  # fmt: skip
                errors.append(Error(code="poses_too_close", detail=detail, where=f"{where}, poses.{b}"))
    return errors


def load_poses(path: Path, building: Map) -> PoseTable:
    """Read and check the pose table at ``path`` for ``building``."""
    where = str(path)
    file = convert(read_toml(path, PoseTableError), PoseFile, where, PoseTableError)
    errors = table_errors(file, building, where)
    if errors:
        raise PoseTableError(errors)
    return PoseTable(building=building, poses=dict(file.poses), frame=file.frame, arrive_m=file.arrive_m,
                     source=where)  # fmt: skip


def find_poses(reference: str, building: Map, relative_to: Path | None = None) -> PoseTable:
    """A pose table by path, or a built-in one by name (``office`` is deploy/poses/office.toml)."""
    try:
        path = resolve(reference, "poses", relative_to)
    except InputError as exc:
        raise PoseTableError(exc.errors) from None
    return load_poses(path, building)
