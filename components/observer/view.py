"""The observer's pure core: what it has heard of a deployment, as a frame of text.

It holds the latest pool, schedule, robot state and pose, the last few
decisions of the task layer (each with its reason), and the peers whose
liveliness tokens are up; :func:`render` draws them.  No Zenoh, no clock, no
terminal here: ``watch.py`` feeds it and prints the frames.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from opportune.components.runtime.clock import format_mission as hms
from opportune.schemas.decisions import Decision
from opportune.schemas.navigation import Pose
from opportune.schemas.pool import TaskPool
from opportune.schemas.schedule import Schedule
from opportune.schemas.state import RobotState


@dataclass
class View:
    robot: str
    pool: TaskPool | None = None
    schedule: Schedule | None = None
    state: RobotState | None = None
    pose: Pose | None = None
    peers: set[str] = field(default_factory=set)
    decisions: deque[Decision] = field(default_factory=lambda: deque(maxlen=3))  # the last few, newest last
    received: int = 0  # messages taken in, so a frame says whether anything arrived
    undecodable: int = 0  # messages on the watched keys that were not what the key carries

    def take(self, value: TaskPool | Schedule | RobotState | Pose | Decision) -> None:
        self.received += 1
        if isinstance(value, TaskPool):
            self.pool = value
        elif isinstance(value, Schedule):
            self.schedule = value
        elif isinstance(value, RobotState):
            self.state = value
        elif isinstance(value, Pose):
            self.pose = value
        elif isinstance(value, Decision):
            self.decisions.append(value)

    def peer(self, name: str, alive: bool) -> None:
        self.received += 1
        (self.peers.add if alive else self.peers.discard)(name)

    @property
    def complete(self) -> bool:
        """Pool, schedule and state have all been heard of."""
        return self.pool is not None and self.schedule is not None and self.state is not None

    def now_s(self) -> int:
        times = [x.t_s for x in (self.state, self.pool) if x is not None]
        return int(max(times)) if times else 0


def render(view: View) -> list[str]:
    """One frame: the robot, the pool, the schedule (lines of text)."""
    lines = [
        f"robot {view.robot} at mission time {hms(view.now_s())}; peers: {', '.join(sorted(view.peers)) or '-'}"
    ]
    lines += _state(view)
    lines += _pool(view.pool)
    lines += _schedule(view.schedule)
    if view.decisions:
        lines.append("decisions (the last ones):")
        for d in view.decisions:
            what = " ".join(x for x in (d.action, d.task_id or d.subtask_id) if x)
            lines.append(f"  {hms(d.t_s):>7} {what}: {d.reason}")
    if view.undecodable:
        lines.append(f"({view.undecodable} messages ignored: they did not decode as their key's type)")
    return lines


def _state(view: View) -> list[str]:
    s = view.state
    if s is None:
        return ["state: none heard yet (the subtask layer publishes it every half second)"]
    running = (
        f"running {s.running.subtask_id} ({100 * s.running.progress:.0f} %, expected end {hms(s.running.expected_end_s)})"
        if s.running
        else "idle"
    )
    out = [f"state: at {s.location}, {running}"]
    extras = []
    if s.held_objects:
        extras.append(f"holding {', '.join(s.held_objects)}")
    if s.blocked_paths:
        extras.append("blocked " + ", ".join(f"{p.a}-{p.b}" for p in s.blocked_paths))
    if s.vip_present:
        extras.append("a VIP is here")
    if s.finished:
        extras.append(f"last {s.finished.subtask_id} {s.finished.outcome}")
    if extras:
        out.append("  " + "; ".join(extras))
    p = view.pose
    if p is not None:
        if p.from_location != p.to_location:
            where = f"between {p.from_location} and {p.to_location} ({100 * p.fraction:.0f} % of the way)"
        else:
            where = f"at {p.from_location}"
        goal = f", towards {p.goal}" if p.goal and p.status == "moving" else ""
        out.append(f"  navigation: {where}, {p.status}{goal}" + (f" ({p.detail})" if p.detail else ""))
    return out


def _pool(pool: TaskPool | None) -> list[str]:
    if pool is None:
        return ["pool: none heard yet (the task layer publishes it when it changes)"]
    out = [f"pool: {len(pool.tasks)} tasks, {len(pool.executed)} subtasks executed"]
    for p in pool.tasks:
        r = p.task.request
        eta = (
            f" expected {hms(p.expected_start_s or 0)}-{hms(p.expected_end_s)}"
            if p.expected_end_s is not None
            else ""
        )
        why = f" ({p.reason})" if p.reason else ""
        out.append(f"  {p.task.id:<24} {p.state:<9} {r.type} for {r.owner}{eta}{why}")
    return out


def _schedule(schedule: Schedule | None) -> list[str]:
    if schedule is None:
        return ["schedule: none heard yet"]
    out = [f"schedule: {len(schedule.entries)} subtasks (computed at {hms(schedule.computed_at_s)})"]
    for e in schedule.entries:
        where = (
            e.start_location
            if e.start_location == e.end_location
            else f"{e.start_location} -> {e.end_location}"
        )
        out.append(f"  {hms(e.start_s):>7}-{hms(e.end_s):<7} {e.subtask_id:<28} {where}")
    return out
