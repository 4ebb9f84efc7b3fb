"""The simulated ROS 2 robot's pure core: Nav2's goal handling, and a robot that drives.

It does what Nav2 does with goals sent on ``/goal_pose`` as seen from outside:
each goal gets a UUID and is ``EXECUTING`` at once; a new goal preempts the one
under way, which ends ``ABORTED``; a cancel ends the goal ``CANCELED``; a goal
whose pose is reached ends ``SUCCEEDED``; ended goals stay listed for
``keep_s`` (as an action server keeps results).  The robot drives straight
towards the pose at ``speed_mps`` of ROS time.

Faults on demand, for the tests: goals towards some poses are aborted after
``abort_after_s`` of driving (:attr:`Motion.abort_near`), or the robot stops
knowing where it is (:meth:`Motion.lose`; from a goal on, with
``lose_pose_at_goal``), so it publishes no pose any more.

No clock and no ROS: ROS time ``t`` (seconds) in, statuses and poses out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

ACCEPTED, EXECUTING, CANCELING, SUCCEEDED, CANCELED, ABORTED = 1, 2, 3, 4, 5, 6
ZERO_UUID = "0" * 32
REACHED_M = 0.01


@dataclass
class SimGoal:
    uuid: str
    x: float
    y: float
    yaw: float
    stamp_s: float  # when it was accepted
    status: int = EXECUTING
    ended_s: float = 0.0
    number: int = 0  # the how-manieth goal taken


@dataclass
class Motion:
    x: float
    y: float
    yaw: float = 0.0
    speed_mps: float = 0.5
    now: float = 0.0
    keep_s: float = 900.0
    abort_near: list[tuple[float, float]] = field(default_factory=list)  # goals to these poses are aborted ...
    abort_after_s: float = 5.0  # ... after driving this long
    lose_pose_at_goal: int | None = None  # from this goal on (1: the first), after lose_after_s of it
    lose_after_s: float = 5.0
    localized: bool = True
    goals: dict[str, SimGoal] = field(default_factory=dict)
    current: str | None = None
    taken: int = 0
    changed: bool = True  # the statuses changed since they were last published

    # -- goals --------------------------------------------------------------------
    def take(self, uuid: str, x: float, y: float, yaw: float, t: float) -> None:
        """A goal arrives: it preempts the one under way."""
        self.advance(t)
        if self.current is not None:
            self._end(self.current, ABORTED)
        self.taken += 1
        self.goals[uuid] = SimGoal(uuid, x, y, yaw, stamp_s=t, number=self.taken)
        self.current = uuid
        self.changed = True

    def cancel(self, uuid: str, t: float) -> list[str]:
        """cancel_goal: the goal ``uuid`` (every active one for the zero UUID); the ones cancelled."""
        self.advance(t)
        hit = [u for u, g in self.goals.items() if g.status in (ACCEPTED, EXECUTING) and uuid in (u, ZERO_UUID)]
        for u in hit:
            self._end(u, CANCELED)
        return hit

    def abort(self, t: float) -> str | None:
        """Abort the goal under way (its UUID), as Nav2 does when it gives up."""
        self.advance(t)
        current = self.current
        if current is not None:
            self._end(current, ABORTED)
        return current

    def lose(self) -> None:
        self.localized = False

    def regain(self) -> None:
        self.localized = True

    # -- time ----------------------------------------------------------------------
    def advance(self, t: float) -> None:
        dt = max(0.0, t - self.now)
        self.now = max(self.now, t)
        goal = self.goals.get(self.current) if self.current is not None else None
        if goal is not None:
            driven = self.now - goal.stamp_s
            if self.lose_pose_at_goal is not None and goal.number >= self.lose_pose_at_goal and driven >= self.lose_after_s:
                self.localized = False
            if any(math.hypot(goal.x - ax, goal.y - ay) < 0.5 for ax, ay in self.abort_near) and driven >= self.abort_after_s:
                self._end(goal.uuid, ABORTED)
            else:
                self._drive(goal, dt)
        for uuid in [u for u, g in self.goals.items() if g.status >= SUCCEEDED and self.now - g.ended_s > self.keep_s]:
            del self.goals[uuid]
            self.changed = True

    def _drive(self, goal: SimGoal, dt: float) -> None:
        dx, dy = goal.x - self.x, goal.y - self.y
        gap = math.hypot(dx, dy)
        step = self.speed_mps * dt
        if gap <= max(step, REACHED_M):
            self.x, self.y, self.yaw = goal.x, goal.y, goal.yaw
            self._end(goal.uuid, SUCCEEDED)
            return
        self.x += dx / gap * step
        self.y += dy / gap * step
        self.yaw = math.atan2(dy, dx)

    def _end(self, uuid: str, status: int) -> None:
        goal = self.goals[uuid]
        goal.status, goal.ended_s = status, self.now
        if self.current == uuid:
            self.current = None
        self.changed = True

    # -- what it publishes ----------------------------------------------------------
    def statuses(self) -> list[tuple[str, int, float]]:
        """Every goal held: (UUID, status, accepted at), oldest first."""
        return [(g.uuid, g.status, g.stamp_s) for g in self.goals.values()]

    def pose(self) -> tuple[float, float, float] | None:
        """Where it is (x, y, yaw), None once it has lost its localization."""
        return (self.x, self.y, self.yaw) if self.localized else None

    @property
    def moving(self) -> bool:
        return self.current is not None


@dataclass
class AmclGate:
    """When AMCL would publish: its filter updates only once the robot moved ``update_m`` or
    turned ``update_rad`` since its last pose (AMCL's update_min_d and update_min_a), so a
    robot standing still publishes no ``amcl_pose``; the first pose always goes out."""

    update_m: float = 0.25
    update_rad: float = 0.2
    last: tuple[float, float, float] | None = None

    def due(self, x: float, y: float, yaw: float) -> bool:
        last = self.last
        if last is not None:
            turned = abs(math.remainder(yaw - last[2], math.tau))
            if math.dist(last[:2], (x, y)) < self.update_m and turned < self.update_rad:
                return False
        self.last = (x, y, yaw)
        return True
