"""The ROS 2 bridge's pure core: Opportune's navigation goals in, Nav2 goals out.

It sits where the navigation layer sits (``data/nav/goal`` in,
``data/nav/pose`` up) and speaks Nav2's public interfaces through the ROS
side (:mod:`.node`), which hands it what ROS says and carries out what it
returns:

- a :class:`NavGoal` (go from ``start`` to ``to``, avoiding the blocked paths)
  becomes a route of locations over the map's open edges, from where the
  robot's pose says it is (a pose between two locations sets off towards
  whichever end makes the route shorter).  With ``route = "waypoints"`` (the
  default) Nav2 gets one goal per location of the route, each the next
  location's pose (:class:`SendGoal`), so Opportune's blocked paths are
  honoured and every location passed is one Nav2 reached; with ``"direct"``
  Nav2 gets the last location only and plans the way itself;
- the statuses of Nav2's goals (:mod:`.goals`) say when a location is
  reached, and fail the move when Nav2 aborts its goal (with Nav2's outcome
  in the reason) or when a goal Opportune did not ask to stop is cancelled;
- the robot's poses are generalized along the route (:mod:`.place`) into
  the :class:`Pose` the subtask layer reads;
- a :class:`NavStop` cancels Nav2's goal (:class:`CancelGoal`);
- no pose at all for ``lost_after_s`` of a move (odometry counts: AMCL is
  silent while the robot stands still), or AMCL silent that long while
  odometry shows the robot moved (:mod:`.sources`), or no answer to a goal within
  ``accept_after_s``, or Nav2 gone (:meth:`Bridge.nav2_gone`): the move
  fails, saying which, and Nav2's goal is cancelled.  A goal Nav2 reports
  reached while the robot's last pose is farther than ``arrive_m`` from
  the location fails too: a move is never reported done that did not happen.

No clock, no ROS, no Zenoh: every method takes the mission time ``now``
(and ``ros_s``, ROS time, where a goal is sent) and returns what to do, in order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from opportune.components.domain.travel import TravelMap
from opportune.schemas.navigation import NavCommand, NavGoal, NavStop, Pose, PoseStatus

from .goals import ABORTED, CANCELED, SUCCEEDED, Ended, GoalBook, GoalSeen, Heard, Started, status_name
from .place import Place, Progress, place_of
from .poses import MapPose, PoseTable
from .sources import PoseSource, PoseSources, Topic

Route = Literal["waypoints", "direct"]


@dataclass(frozen=True)
class SendGoal:
    """Send Nav2 a goal: ``location``'s pose in the table's frame."""

    send: int
    goal_id: str  # Opportune's goal (a NavGoal's goal_id) this is a step of
    location: str
    pose: MapPose
    frame: str


@dataclass(frozen=True)
class CancelGoal:
    """Ask Nav2 to cancel the goal ``uuid`` (32 hex digits)."""

    send: int
    goal_id: str
    uuid: str
    why: str


@dataclass(frozen=True)
class Up:
    """A pose for the layer above: at once when ``changed``, else at the layer's period."""

    pose: Pose
    changed: bool


Out = SendGoal | CancelGoal | Up | Heard


@dataclass
class RobotPose:
    x: float
    y: float
    yaw: float
    at_s: float  # mission time it was heard


@dataclass
class Move:
    """The NavGoal under way: its route and the Nav2 goal of its current step."""

    goal: NavGoal
    progress: Progress
    started_s: float
    send: int = 0  # the Nav2 goal under way (0: none)
    target: str = ""  # its location
    sent_s: float = 0.0
    resends: int = 0
    arriving_s: float | None = None  # Nav2 said the target was reached, the poses do not show it yet
    aborted_s: float | None = None  # Nav2 aborted the goal; its result (the action's), which says why, is awaited
    under_way: bool = False  # a pose has shown the robot off its start


@dataclass
class Bridge:
    table: PoseTable
    robot: str
    route: Route = "waypoints"
    lost_after_s: float = 60.0  # mission seconds of a move without a pose (:mod:`.sources`): the robot is lost
    pose_source: PoseSource = "auto"  # auto: amcl_pose once heard, else odom
    amcl_moved_m: float = 1.0  # metres odometry may show the robot moved with AMCL silent, lost_after_s on
    accept_after_s: float = 60.0  # mission seconds for Nav2 to show a goal it was sent, before a resend
    resends: int = 1  # goals sent again before the move fails for want of an answer
    confirm_after_s: float = 30.0  # mission seconds for the poses to show a location Nav2 says it reached
    status_topic: str = "/navigate_to_pose/_action/status"
    goal_topic: str = "/goal_pose"
    # goals go through the NavigateToPose action, whose result says why Nav2 aborted one: a failure
    # waits this long (mission seconds) for it, to give Nav2's own outcome in the reason
    results: bool = False
    result_wait_s: float = 2.0
    outcomes: dict[str, str] = field(default_factory=dict)  # uuid -> Nav2's outcome (the action's result)
    stopped_why: dict[int, str] = field(default_factory=dict)  # send -> why, for goals stopped before Nav2 showed them
    book: GoalBook = field(default_factory=GoalBook)
    move: Move | None = None
    goal: NavGoal | None = None  # the last goal given (kept after it ends, for its poses)
    status: PoseStatus = "idle"
    detail: str = ""
    pose: RobotPose | None = None
    place: Place | None = None
    sends: int = 0
    ros_s: float = 0.0  # the last ROS time given
    sources: PoseSources = field(init=False)

    def __post_init__(self) -> None:
        self.sources = PoseSources(self.pose_source, self.amcl_moved_m)

    # -- from the layer above ----------------------------------------------------------
    def command(self, cmd: NavCommand, now: float, ros_s: float) -> list[Out]:
        if isinstance(cmd, NavStop):
            return self._stop(cmd, now)
        if self.move is not None and cmd.goal_id == self.move.goal.goal_id and self.status == "moving":
            return self._reroute(cmd, now, ros_s)
        return self._go(cmd, now, ros_s)

    def _go(self, goal: NavGoal, now: float, ros_s: float) -> list[Out]:
        # A goal under way is replaced: the new Nav2 goal preempts it, and where no
        # new one goes out (a fault, or already there) it is cancelled.
        old = self.move
        stop_old = self._cancel(old, "replaced by a new goal") if old is not None else []
        self.goal, self.move = goal, None
        unknown = [x for x in (goal.start, goal.to) if x not in self.table.poses]
        if unknown:
            why = f"no pose for {', '.join(unknown)} in the pose table {self.table.source}"
            return stop_old + self._fail(now, why)
        route = self._route(goal)
        if route is None:
            return stop_old + self._fail(now, f"no open path from {self._here(goal)} to {goal.to}")
        progress = Progress(self.table, route, lookahead=0 if self.route == "waypoints" else 1_000)
        if self.pose is not None and len(route) > 1:
            progress.place(self.pose.x, self.pose.y)  # where on its first edge the robot is
        self.move = Move(goal=goal, progress=progress, started_s=now)
        if len(route) == 1:
            progress.reached = True
            self.move = None
            return stop_old + self._say(now, "arrived", Place(goal.to, goal.to))
        self.status, self.detail = "moving", ""
        out = self._send(now, ros_s)  # preempts the old goal, if any: its end is nobody's failure
        return out + self._say(now, "moving", self._placed(progress))

    def _reroute(self, goal: NavGoal, now: float, ros_s: float) -> list[Out]:
        """The same goal again, with other paths to avoid: a new route from here on;
        Nav2's goal is replaced only when the next location changed."""
        move = self.move
        assert move is not None
        route = self._route(goal)
        if route is None:
            cancels = self._cancel(move, "no open path left")
            return cancels + self._fail(now, f"no open path from {self._here(goal)} to {goal.to}")
        move.goal, self.goal = goal, goal
        move.progress = Progress(self.table, route, lookahead=move.progress.lookahead)
        if self.pose is not None and len(route) > 1:
            move.progress.place(self.pose.x, self.pose.y)
        if len(route) > 1 and self._next_target(move) == move.target:
            return self._say(now, "moving", self._placed(move.progress))
        return self._send(now, ros_s) + self._say(now, "moving", self._placed(move.progress))

    def _stop(self, stop: NavStop, now: float) -> list[Out]:
        move = self.move
        if move is None or stop.goal_id != move.goal.goal_id:
            return []
        out = self._cancel(move, "stopped by the layer above")
        self.move = None
        self.status, self.detail = "stopped", "stopped by the layer above"
        return out + [Up(self._pose(now, self.place or Place(move.progress.here, move.progress.here)), True)]

    # -- from Nav2 --------------------------------------------------------------------
    def on_statuses(self, statuses: list[GoalSeen], now: float, ros_s: float) -> list[Out]:
        out: list[Out] = []
        for change in self.book.seen(statuses):
            if isinstance(change, Heard):
                out.append(change)
            elif isinstance(change, Started):
                if change.uuid in self.book.cancel_asked:  # stopped before Nav2 showed it: cancel it now
                    why = self.stopped_why.pop(change.send, "stopped") + ", before Nav2 showed the goal"
                    out.append(CancelGoal(change.send, self._goal_of(change.send), change.uuid, why))
            elif self.move is not None and change.send == self.move.send:
                out += self._ended(change, now, ros_s)
        return out

    def _ended(self, end: Ended, now: float, ros_s: float) -> list[Out]:
        move = self.move
        assert move is not None
        where = f"the goal to {move.target} ({self.table.frame} {_xy(self.table.of(move.target))})"
        if end.status == SUCCEEDED:
            return self._reached(move, now, ros_s)
        if end.status == CANCELED:
            why = "Nav2 cancelled " + where + ", which Opportune did not ask for"
        elif end.preempted_by:
            why = (f"Nav2 aborted {where}: another goal took over that Opportune did not send "
                   f"(goal {end.preempted_by[:8]})")  # fmt: skip
        else:
            uuid = self.book.uuid_of(move.send)
            if self.results and uuid is not None and uuid not in self.outcomes:
                move.aborted_s = now  # the result, which says why, is on its way (outcome(), else tick())
                return []
            why = self._aborted(move)
        return self._fail(now, why)

    def _aborted(self, move: Move) -> str:
        where = f"the goal to {move.target} ({self.table.frame} {_xy(self.table.of(move.target))})"
        uuid = self.book.uuid_of(move.send)
        said = self.outcomes.get(uuid, "") if uuid is not None else ""
        if said:
            return f"Nav2 aborted {where} (GoalStatus {status_name(ABORTED)}; {said})"
        if self.results:
            return (f"Nav2 aborted {where} (GoalStatus {status_name(ABORTED)}; its result, which would say why, "
                    f"did not come within {self.result_wait_s:g} s)")  # fmt: skip
        return f"Nav2 aborted {where} (GoalStatus {status_name(ABORTED)})"

    def outcome(self, uuid: str, said: str, now: float) -> list[Out]:
        """The action's result of goal ``uuid``: Nav2's own outcome (``said``, e.g. its error code and
        message), which an abort's reason gives."""
        self.outcomes[uuid] = said
        if len(self.outcomes) > 1000:
            self.outcomes.pop(next(iter(self.outcomes)))
        move = self.move
        if move is None or move.aborted_s is None or self.book.uuid_of(move.send) != uuid:
            return []
        return self._fail(now, self._aborted(move))

    def _reached(self, move: Move, now: float, ros_s: float) -> list[Out]:
        """Nav2 says the goal's pose is reached: so it is once a pose within ``arrive_m``
        shows it (the last pose heard may be older than the status), else the move fails."""
        target = move.target
        if self.pose is not None and self.table.distance(target, self.pose.x, self.pose.y) > self.table.arrive_m:
            if move.arriving_s is None:
                move.arriving_s = now
            if now - move.arriving_s <= self.confirm_after_s:
                return []  # a pose to come says it; tick() gives up
            gap = self.table.distance(target, self.pose.x, self.pose.y)
            return self._fail(now, f"Nav2 says it reached {target}, but the robot's pose is {gap:.1f} m from "
                                   f"{target}'s (more than arrive_m, {self.table.arrive_m:g} m)")  # fmt: skip
        move.arriving_s = None
        move.progress.reach(target)
        if move.progress.reached:
            self.move = None
            return self._say(now, "arrived", Place(target, target))
        return self._send(now, ros_s) + self._say(now, "moving", Place(target, target))

    def on_pose(self, x: float, y: float, yaw: float, now: float, ros_s: float | None = None,
                topic: Topic = "amcl", stamp_s: float | None = None) -> list[Out]:  # fmt: skip
        """A pose of the robot (x, y in metres, yaw in radians, in the table's frame) heard on
        ``topic`` (stamped ``stamp_s``, ROS time); ``ros_s`` the ROS time now (for a goal it leads
        to), else the last one given.
        Odometry once AMCL gives the position only says the robot is there (:mod:`.sources`)."""
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            return []  # a driver's NaN says nothing of where the robot is
        if not self.sources.heard(topic, x, y, now, stamp_s):
            return []
        self.pose = RobotPose(x, y, yaw, now)
        if self.move is not None and self.move.arriving_s is not None:
            reached = self._reached(self.move, now, self.ros_s if ros_s is None else ros_s)
            if reached:
                return reached
        if self.move is not None:
            before = self.place
            place = self._placed(self.move.progress)
            changed = before is None or (before.from_location, before.to_location) != (
                place.from_location, place.to_location)  # fmt: skip
            if not self.move.under_way and place.fraction > 0:
                self.move.under_way = changed = True  # the robot set off: the layer above hears it at once
            self.place = place
            return [Up(self._pose(now, place), changed)]
        self.place = place_of(self.table, x, y)
        return [Up(self._pose(now, self.place), False)]

    # -- time -----------------------------------------------------------------------
    def tick(self, now: float, ros_s: float) -> list[Out]:
        move = self.move
        if move is None:
            return []
        lost = self.sources.lost(now, move.started_s, self.lost_after_s)
        if lost is not None:
            return self._cancel(move, "the robot is lost") + self._fail(now, lost)
        if move.arriving_s is not None and now - move.arriving_s > self.confirm_after_s:
            return self._reached(move, now, ros_s)
        if move.aborted_s is not None:
            return self._fail(now, self._aborted(move)) if now - move.aborted_s > self.result_wait_s else []
        waiting = self.book.uuid_of(move.send) is None
        if waiting and now - move.sent_s > self.accept_after_s:
            if move.resends < self.resends:
                move.resends += 1
                return self._send(now, ros_s, resend=True)
            self.book.forget_awaiting()
            return self._fail(now, f"Nav2 showed no goal on {self.status_topic} within {self.accept_after_s:g} s "
                                   f"of mission time after {1 + move.resends} sends on {self.goal_topic}: "
                                   "is Nav2's bt_navigator up on this ROS domain?")  # fmt: skip
        return []

    def rejected(self, uuid: str, now: float) -> list[Out]:
        """Nav2 refused the goal ``uuid`` (through the action: it never ran)."""
        move = self.move
        if move is None or self.book.uuid_of(move.send) != uuid:
            return []
        return self._fail(now, f"Nav2 rejected the goal to {move.target}")

    def nav2_gone(self, now: float, why: str) -> list[Out]:
        """The ROS side says Nav2 went away (its status topic has no publisher left)."""
        if self.move is None:
            return []
        return self._fail(now, why)

    def pose_now(self, now: float) -> Pose | None:
        """The last pose again (for the layer's period), None before any is known."""
        return self._pose(now, self.place) if self.place is not None else None

    # -- steps ------------------------------------------------------------------------
    def _route(self, goal: NavGoal) -> list[str] | None:
        """The locations from where the robot is to ``goal.to``; the first is the one behind it."""
        travel = TravelMap(self.table.building, [(p.a, p.b) for p in goal.avoid])
        here = self.place if self.pose is not None else None
        if here is None or here.at is not None or here.fraction == 0.0:
            return travel.path(here.from_location if here is not None else goal.start, goal.to)
        # between two locations: on ahead, or back, whichever is the shorter way
        a, b, f = here.from_location, here.to_location, here.fraction
        edge = min((e.travel_s for e in self.table.building.edges if {e.a, e.b} == {a, b}), default=None)
        if edge is None or frozenset((a, b)) in travel.blocked:
            return travel.path(a if f < 0.5 else b, goal.to)
        options = []
        for behind, ahead, part in ((a, b, 1 - f), (b, a, f)):
            rest = travel.d(ahead, goal.to)
            if rest is not None:
                options.append((part * edge + rest, ahead != b, behind, ahead))
        if not options:
            return None
        _, _, behind, ahead = min(options)
        onward = travel.path(ahead, goal.to)
        assert onward is not None
        return [behind, *onward]

    def _here(self, goal: NavGoal) -> str:
        return self.place.from_location if self.place is not None else goal.start

    def _next_target(self, move: Move) -> str:
        route, leg = move.progress.route, move.progress.leg
        return route[-1] if self.route == "direct" else route[min(leg + 1, len(route) - 1)]

    def _send(self, now: float, ros_s: float, resend: bool = False) -> list[Out]:
        self.ros_s = ros_s
        move = self.move
        assert move is not None
        self.sends += 1
        move.send, move.target, move.sent_s = self.sends, self._next_target(move), now
        if not resend:
            move.resends = 0
        self.book.sent(move.send, ros_s)
        return [SendGoal(move.send, move.goal.goal_id, move.target, self.table.of(move.target), self.table.frame)]

    def _cancel(self, move: Move, why: str) -> list[Out]:
        uuid = self.book.cancel(move.send) if move.send else None
        if uuid is None and move.send:
            self.stopped_why[move.send] = why  # said when Nav2 shows the goal, and it is cancelled then
            if len(self.stopped_why) > 100:
                self.stopped_why.pop(next(iter(self.stopped_why)))
        return [CancelGoal(move.send, move.goal.goal_id, uuid, why)] if uuid is not None else []

    def _fail(self, now: float, why: str) -> list[Out]:
        self.move = None
        self.status, self.detail = "failed", why
        place = self.place
        if place is None:
            place = Place(self.goal.start, self.goal.start) if self.goal is not None else self._nowhere()
        return [Up(self._pose(now, place), True)]

    def _say(self, now: float, status: PoseStatus, place: Place) -> list[Out]:
        self.status, self.place = status, place
        if status != "failed":
            self.detail = ""
        return [Up(self._pose(now, place), True)]

    def _placed(self, progress: Progress) -> Place:
        if self.pose is None:
            return Place(progress.here, progress.route[min(progress.leg + 1, progress.edges)])
        return progress.place(self.pose.x, self.pose.y)

    def _nowhere(self) -> Place:
        first = self.table.building.locations[0].name
        return Place(first, first)

    def _goal_of(self, send: int) -> str:
        return self.goal.goal_id if self.goal is not None else f"send {send}"

    def _pose(self, now: float, place: Place) -> Pose:
        goal = self.goal
        return Pose(
            robot=self.robot,
            t_s=round(max(0.0, now), 3),
            from_location=place.from_location,
            to_location=place.to_location,
            fraction=place.fraction,
            goal_id=goal.goal_id if goal else None,
            goal=goal.to if goal else None,
            status=self.status,
            detail=self.detail[:2000],
        )


def _xy(p: MapPose) -> str:
    return f"x {p.x:.2f} y {p.y:.2f}"
