"""Pure: is any fleet task held by two robots at once?

The fleet publishes each assignment (``data/assignments``: the fleet's task
id, the robot, the id that robot's user layer gave it); each robot publishes
its pool.  :class:`Holders` is fed both in the order they arrive and keeps,
for every robot, which fleet tasks its last pool holds not over; a fleet task
in two robots' pools at once is held twice, once per such moment (the first
time each pair is seen).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from opportune.schemas.fleet import Assignment
from opportune.schemas.pool import TaskPool

OVER = frozenset({"done", "cancelled", "rejected"})


@dataclass
class Holders:
    fleet_id: dict[tuple[str, str], str] = field(default_factory=dict)  # (robot, its task id) -> the fleet's
    holding: dict[str, set[str]] = field(default_factory=dict)  # robot -> its robot task ids not over
    twice: list[str] = field(default_factory=list)  # each fleet task seen held by two robots, and when
    _said: set[tuple[str, frozenset[str]]] = field(default_factory=set)

    def assignment(self, a: Assignment) -> None:
        if a.robot and a.robot_task_id:
            self.fleet_id[(a.robot, a.robot_task_id)] = a.task_id
            self._look(a.t_s)

    def pool(self, robot: str, pool: TaskPool) -> None:
        self.holding[robot] = {p.task.id for p in pool.tasks if p.state not in OVER}
        self._look(pool.t_s)

    def _look(self, t_s: int) -> None:
        by_task: dict[str, set[str]] = {}
        for robot, ids in self.holding.items():
            for robot_task in ids:
                fid = self.fleet_id.get((robot, robot_task))
                if fid is not None:
                    by_task.setdefault(fid, set()).add(robot)
        for fid, robots in by_task.items():
            key = (fid, frozenset(robots))
            if len(robots) > 1 and key not in self._said:
                self._said.add(key)
                self.twice.append(f"{fid} held by {', '.join(sorted(robots))} at {t_s} s")
