"""Nav2's goal statuses, told apart: which goal is ours and what became of it.

Nav2's ``navigate_to_pose`` action publishes every goal it holds, with its
status, on ``/navigate_to_pose/_action/status``
(``action_msgs/msg/GoalStatusArray``: a goal id, a 16-byte UUID, the time it
was accepted, and a status code).  A goal sent as a ``PoseStamped`` on
``/goal_pose`` is turned into such a goal by Nav2's bt_navigator, under a UUID
the sender never learns: so a goal that appears on the status topic after
Opportune sent one, and was accepted no earlier than the send (less
``slack_s`` for the clocks of two computers, or a ``/clock`` that reaches the
robot late), is taken as Opportune's; the
UUIDs appear in the order of the sends, and so they are handed out.  Through
the ``NavigateToPose`` action itself (where ``nav2_msgs`` imports) the UUID is
known at once (:meth:`GoalBook.sent` with ``uuid``).

What each outcome means for Opportune (:class:`Ended`):

- ``SUCCEEDED``: the goal's pose was reached;
- ``CANCELED``: what Opportune asked for (a stop), or, when it did not ask,
  someone else stopped the robot, which fails the move;
- ``ABORTED``: Nav2 gave up (no path, a controller or planner failure, a
  recovery that did not help), which fails the move.  A new goal preempts
  the one Nav2 runs, and Nav2 reports the preempted one ``ABORTED``: a goal
  Opportune itself replaced (a new route) is *superseded* and its end is
  nobody's failure; one that a goal Opportune did not send preempted fails,
  saying so.

No clock and no ROS: statuses come in as :class:`GoalSeen` values.
"""

from __future__ import annotations

from dataclasses import dataclass, field

# action_msgs/msg/GoalStatus
UNKNOWN, ACCEPTED, EXECUTING, CANCELING, SUCCEEDED, CANCELED, ABORTED = range(7)
STATUS_NAMES = {
    UNKNOWN: "UNKNOWN",
    ACCEPTED: "ACCEPTED",
    EXECUTING: "EXECUTING",
    CANCELING: "CANCELING",
    SUCCEEDED: "SUCCEEDED",
    CANCELED: "CANCELED",
    ABORTED: "ABORTED",
}
ACTIVE = frozenset({ACCEPTED, EXECUTING, CANCELING})
TERMINAL = frozenset({SUCCEEDED, CANCELED, ABORTED})
ZERO_UUID = "0" * 32
# action_msgs/srv/CancelGoal's return codes
CANCEL_MEANING = {0: "ERROR_NONE", 1: "ERROR_REJECTED", 2: "ERROR_UNKNOWN_GOAL_ID", 3: "ERROR_GOAL_TERMINATED"}  # CancelGoal with this UUID (and a zero stamp) cancels every goal


def status_name(code: int) -> str:
    return STATUS_NAMES.get(code, f"status {code}")


@dataclass(frozen=True)
class GoalSeen:
    """One entry of a GoalStatusArray: the goal's UUID as 32 hex digits, its status,
    and when the server accepted it (ROS time in seconds; 0 when the server says none)."""

    uuid: str
    status: int
    stamp_s: float = 0.0


@dataclass(frozen=True)
class Started:
    send: int  # Opportune's number for the goal it sent
    uuid: str


@dataclass(frozen=True)
class Ended:
    send: int
    uuid: str
    status: int  # SUCCEEDED, CANCELED or ABORTED
    asked: bool = False  # CANCELED: Opportune asked for it
    preempted_by: str | None = None  # ABORTED while a goal Opportune did not send took over


@dataclass(frozen=True)
class Heard:
    """A status change of any goal, ours (``send``) or not: what the recorder keeps."""

    uuid: str
    status: int
    send: int | None


Change = Started | Ended | Heard


@dataclass
class _Send:
    send: int
    ros_s: float  # ROS time of the send
    superseded: bool = False


@dataclass
class GoalBook:
    """Opportune's goals among every goal on Nav2's status topic."""

    slack_s: float = 2.0  # how much earlier (ROS seconds) than our send a goal's stamp may be and still be ours
    awaiting: list[_Send] = field(default_factory=list)  # sends whose UUID has not shown, oldest first
    ours: dict[str, _Send] = field(default_factory=dict)  # uuid -> its send
    last: dict[str, int] = field(default_factory=dict)  # uuid -> the last status heard
    cancel_asked: set[str] = field(default_factory=set)
    cancel_when_seen: set[int] = field(default_factory=set)  # sends stopped before their UUID showed
    foreign_active: set[str] = field(default_factory=set)  # goals not ours, under way

    # -- what Opportune does -----------------------------------------------------
    def sent(self, send: int, ros_s: float, uuid: str | None = None) -> None:
        """A goal went out: every earlier one of ours is superseded (the new one preempts it)."""
        for s in [*self.awaiting, *self.ours.values()]:
            s.superseded = True
        entry = _Send(send, ros_s)
        if uuid is None:
            self.awaiting.append(entry)
        else:
            self.ours[uuid] = entry

    def known_as(self, send: int, uuid: str) -> None:
        """The UUID of send ``send`` is known (the action's goal: chosen by the sender)."""
        entry = next((s for s in self.awaiting if s.send == send), None)
        if entry is not None:
            self.awaiting.remove(entry)
            self.ours[uuid] = entry

    def uuid_of(self, send: int) -> str | None:
        return next((u for u, s in self.ours.items() if s.send == send), None)

    def cancel(self, send: int) -> str | None:
        """Opportune stops goal ``send``: the UUID to cancel, or None when it has not shown yet
        (it is cancelled when it does: :meth:`seen` says so with a ``Started``)."""
        uuid = self.uuid_of(send)
        if uuid is None:
            self.cancel_when_seen.add(send)
            return None
        self.cancel_asked.add(uuid)
        return uuid

    def waiting_since(self) -> float | None:
        """The ROS time of the oldest send of ours not yet seen on the status topic."""
        live = [s.ros_s for s in self.awaiting if not s.superseded]
        return min(live) if live else None

    # -- what Nav2 says ----------------------------------------------------------
    def seen(self, statuses: list[GoalSeen]) -> list[Change]:
        """One GoalStatusArray: the changes it brings, in order."""
        fresh = [g for g in sorted(statuses, key=lambda g: (g.stamp_s, g.uuid)) if self.last.get(g.uuid) != g.status]
        # First who is who (a goal that preempts ours is known as such before ours ends) ...
        for g in fresh:
            if g.uuid not in self.last and g.uuid not in self.ours:
                self._claim(g)
            if g.uuid not in self.ours:
                (self.foreign_active.add if g.status in ACTIVE else self.foreign_active.discard)(g.uuid)
        # ... then what became of each.
        out: list[Change] = []
        for g in fresh:
            new = g.uuid not in self.last
            self.last[g.uuid] = g.status
            mine = self.ours.get(g.uuid)
            out.append(Heard(g.uuid, g.status, mine.send if mine else None))
            if mine is None:
                continue
            if new:
                out.append(Started(mine.send, g.uuid))
            if g.status in TERMINAL and not mine.superseded:
                preempted = next(iter(sorted(self.foreign_active)), None) if g.status == ABORTED else None
                out.append(Ended(mine.send, g.uuid, g.status, g.uuid in self.cancel_asked, preempted))
        return out

    def _claim(self, g: GoalSeen) -> None:
        """A goal never seen before: ours when a send awaits one and it was accepted after that send."""
        if not self.awaiting:
            return
        first = self.awaiting[0]
        if g.stamp_s and g.stamp_s < first.ros_s - self.slack_s:
            return  # older than our send: someone else's (or from before we started)
        self.awaiting.pop(0)
        self.ours[g.uuid] = first
        if first.send in self.cancel_when_seen:
            self.cancel_when_seen.discard(first.send)
            self.cancel_asked.add(g.uuid)

    def forget_awaiting(self) -> None:
        """Stop waiting for the UUIDs of sends that never showed (a goal given up)."""
        for s in self.awaiting:
            s.superseded = True
