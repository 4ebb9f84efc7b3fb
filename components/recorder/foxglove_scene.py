"""Pure: wire samples as Foxglove messages, for recordings and the live stream.

- decisions, events, task statuses, peers coming and going and each peer's own log
  lines (``data/log``) as ``foxglove.Log`` on ``foxglove/log`` (the Log panel, named
  ``<robot>/<peer>``: filter by it there);
- the building (``foxglove/map``) and each robot (``foxglove/scene``) as ``foxglove.SceneUpdate``,
  in the frame ``building`` (the 3D panel): each location a sphere with its
  name, the paths as lines (blocked ones red), each robot a cube where its
  state or its navigation pose says, the floors 4 m apart.

Positions come from the map's layout (``domain/layout.py``), scaled to metres.
No Zenoh, no clock: records in, records out.
"""

from __future__ import annotations

import msgspec

from opportune.components.domain.layout import Layout
from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Event
from opportune.schemas.logs import LogLevel, LogLine
from opportune.schemas.navigation import Pose as NavPose
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus

from .channels import Record
from .foxglove_schemas import (
    ERROR,
    INFO,
    WARNING,
    Color,
    CubePrimitive,
    LinePrimitive,
    Log,
    Pose,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Vector3,
    time_of,
)  # fmt: skip

LOG_TOPIC = "foxglove/log"
SCENE_TOPIC = "foxglove/scene"  # the robots
MAP_TOPIC = "foxglove/map"  # the building: a topic of its own, so a seek keeps it (its last message)
FRAME = "building"
METRES = 40.0  # a floor's box is 40 m across
FLOOR_M = 4.0
PLACE = Color(0.35, 0.4, 0.45)
PATH = Color(0.6, 0.64, 0.68)
BLOCKED = Color(0.75, 0.22, 0.17)
PEER_LEVELS: dict[LogLevel, int] = {"DEBUG": 1, "INFO": INFO, "WARNING": WARNING, "ERROR": ERROR, "CRITICAL": 5}
ROBOTS = [Color(0.48, 0.25, 0.71), Color(0.83, 0.33, 0.0), Color(0.09, 0.63, 0.52)]


class FoxgloveView:
    """What one stream has seen: where each robot is, which paths are blocked."""

    def __init__(self, building: Layout | None, map_every_s: float = 10.0) -> None:
        self.layout = building
        # the map again every so often (and at once when a path is blocked or opened),
        # so a client that joins late, or a seek, finds the building
        self.map_every_ns = int(map_every_s * 1e9)
        self.map_sent_ns = 0
        self.at = {p.name: p for p in building.places} if building else {}
        self.blocked: frozenset[frozenset[str]] | None = None  # None: the map not sent yet
        self.robots: dict[str, int] = {}

    def records(self, record: Record) -> list[Record]:
        """The Foxglove records a wire record gives (none for most)."""
        topic, ns = record.topic, record.log_time_ns
        parts = topic.split("/")
        robot = parts[1] if len(parts) > 2 else "?"
        try:
            if topic.endswith("/data/decisions"):
                d = decode(record.data, Decision)
                text = f"{d.action} {d.task_id or ''} {d.subtask_id or ''}".split()
                gains = "; gains " + ", ".join(f"{k} g={v}" for k, v in d.gains.items()) if d.gains else ""
                return [self._log(ns, WARNING if d.action in ("cancel", "reject") else INFO,
                                  f"{' '.join(text)}: {d.reason}{gains}", f"{robot}/task")]  # fmt: skip
            if topic.endswith("/data/events"):
                e: Event = decode(record.data, Event)
                kind = type(e).__name__.lower()
                return [self._log(ns, WARNING, f"{kind} {e.parameter} ({e.scope}) for {e.task_id or ', '.join(e.tasks)}: {e.detail}", f"{robot}/monitor")]  # fmt: skip
            if topic.endswith("/data/log"):  # a peer's own line, as its log has it
                line = decode(record.data, LogLine)
                return [self._log(ns, PEER_LEVELS[line.level], line.message, f"{robot}/{line.peer}", line.file,
                                  line.line)]  # fmt: skip
            if "/data/status/" in topic:
                s = decode(record.data, TaskStatus)
                level = ERROR if s.state in ("cancelled", "rejected") else INFO
                return [self._log(ns, level, f"{s.task_id} {s.state}" + (f": {s.reason}" if s.reason else ""), f"{robot}/user")]  # fmt: skip
            if "/alive/" in topic:
                alive = msgspec.json.decode(record.data).get("alive", False)
                return [self._log(ns, INFO if alive else ERROR, f"{parts[-1]} {'is up' if alive else 'went away'}", f"{robot}/{parts[-1]}")]  # fmt: skip
            if topic.endswith("/data/state"):
                state = decode(record.data, RobotState)
                out = self._map(ns, state)
                if state.location in self.at:
                    out.append(self._robot(ns, robot, self._xyz(state.location), state))
                return out
            if topic.endswith("/data/nav/pose"):
                pose = decode(record.data, NavPose)
                if pose.from_location in self.at and pose.to_location in self.at:
                    a, b = self._xyz(pose.from_location), self._xyz(pose.to_location)
                    f = pose.fraction
                    where = Vector3(a.x + (b.x - a.x) * f, a.y + (b.y - a.y) * f, a.z + (b.z - a.z) * f)
                    return [self._robot(ns, robot, where, None)]
        except (DecodeError, msgspec.DecodeError, AttributeError):
            return []  # the wire channel keeps what it got; nothing to draw from it
        return []

    # -- Log -------------------------------------------------------------------
    def _log(self, ns: int, level: int, message: str, name: str, file: str = "", line: int = 0) -> Record:
        log = Log(timestamp=time_of(ns), level=level, message=message, name=name, file=file, line=line)
        return Record(topic=LOG_TOPIC, schema="foxglove.Log", message_encoding="json",
                      log_time_ns=ns, publish_time_ns=ns, data=msgspec.json.encode(log))  # fmt: skip

    # -- the scene -------------------------------------------------------------
    def _xyz(self, name: str) -> Vector3:
        p = self.at[name]
        floor = self.layout.floors.index(p.floor) if self.layout else 0
        return Vector3(p.x * METRES, (1 - p.y) * METRES, floor * FLOOR_M)

    def _map(self, ns: int, state: RobotState) -> list[Record]:
        blocked = frozenset(frozenset((p.a, p.b)) for p in state.blocked_paths)
        if self.layout is None or (blocked == self.blocked and ns - self.map_sent_ns < self.map_every_ns):
            return []
        self.blocked, self.map_sent_ns = blocked, ns
        t = time_of(ns)
        places = [
            SceneEntity(timestamp=t, frame_id=FRAME, id=f"place/{p.name}",
                        spheres=[SpherePrimitive(pose=Pose(self._xyz(p.name)), size=Vector3(0.8, 0.8, 0.8), color=PLACE)],
                        texts=[TextPrimitive(pose=Pose(_up(self._xyz(p.name), 1.0)), text=p.name)])  # fmt: skip
            for p in self.layout.places
        ]
        open_points: list[Vector3] = []
        shut_points: list[Vector3] = []
        for e in self.layout.passages:
            (shut_points if frozenset((e.a, e.b)) in blocked else open_points).extend([self._xyz(e.a), self._xyz(e.b)])
        lines = [LinePrimitive(points=open_points, color=PATH)]
        if shut_points:
            lines.append(LinePrimitive(points=shut_points, color=BLOCKED, thickness=0.4))
        paths = SceneEntity(timestamp=t, frame_id=FRAME, id="paths", lines=lines)
        return [self._scene(ns, SceneUpdate(entities=[*places, paths]), MAP_TOPIC)]

    def _robot(self, ns: int, robot: str, where: Vector3, state: RobotState | None) -> Record:
        colour = ROBOTS[self.robots.setdefault(robot, len(self.robots)) % len(ROBOTS)]
        label = robot
        if state is not None and state.running is not None:
            label += f": {state.running.subtask_id} {round(100 * state.running.progress)} %"
        entity = SceneEntity(timestamp=time_of(ns), frame_id=FRAME, id=f"robot/{robot}",
                             cubes=[CubePrimitive(pose=Pose(_up(where, 0.6)), size=Vector3(1.2, 1.2, 1.2), color=colour)],
                             texts=[TextPrimitive(pose=Pose(_up(where, 2.0)), text=label, color=colour)])  # fmt: skip
        return self._scene(ns, SceneUpdate(entities=[entity]))

    def _scene(self, ns: int, update: SceneUpdate, topic: str = SCENE_TOPIC) -> Record:
        return Record(topic=topic, schema="foxglove.SceneUpdate", message_encoding="json",
                      log_time_ns=ns, publish_time_ns=ns, data=msgspec.json.encode(update))  # fmt: skip


def _up(v: Vector3, dz: float) -> Vector3:
    return Vector3(v.x, v.y, v.z + dz)
