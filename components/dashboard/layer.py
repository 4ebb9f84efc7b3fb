"""The dashboard as a layer: what it subscribes to, what it asks, on the layer API.

It listens, by role, to what the robots publish upward (pool, schedule, state,
pose, events, decisions, world changes, liveliness) and to what the namespace
people address says (task statuses, a fleet's assignments); it asks the user
layer (``srv/user``: submit, cancel, the same requests as any client) and the
task layers (``srv/tasks``: a snapshot, so a page opened on an idle robot shows
its state at once).  A fleet is watched by pointing the robot roles at
``opportune/*/...`` (``opportune dashboard --deployment fleet`` does), and each
robot's ``srv/tasks`` is a role of its own (``<robot>.tasks``), as the fleet
layer names them.

Every role is a topic of the table (``schemas/topics.py``), so under a
security profile the dashboard's certificate (``dashboard``) gets exactly
these rights.  Handlers run on the layer's main loop and only update the board;
each tick sends what changed to the pages.  Every ask goes through
:meth:`Link.ask`: it never blocks, and its answer comes back on the main loop,
which hands it to whoever waits (an HTTP request's future on the web thread,
or the board).  The board is shared with the web thread under one lock.
"""

from __future__ import annotations

import functools
import logging
import sys
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.domain.layout import Layout, layout
from opportune.components.runtime.timeofday import MissionDay, TimeError, mission_day
from opportune.components.runtime.wire import SUBMIT_FIELDS, older_peer_refused
from opportune.layer import Layer, LayerConfig, Link, Use, asks, run_layer, subscribes, watches
from opportune.schemas import topics
from opportune.schemas.codec import encode
from opportune.schemas.common import Error, Name
from opportune.schemas.fleet import Assignment
from opportune.schemas.keys import Keys
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import (
    Accepted,
    Cancel,
    GetHistory,
    GetSnapshot,
    History,
    Rejected,
    Submit,
)
from opportune.schemas.task import TaskRequest
from opportune.schemas.version import EARLIER

from .board import Board, Clock, View
from .form import Form, form_of

if TYPE_CHECKING:
    from .web import Answered

log = logging.getLogger("opportune.dashboard")
M = TypeVar("M")  # what one of its roles carries

# role -> its topic (schemas/topics.py): what the robots publish upward; these
# roles may be pointed at opportune/*/... for a fleet
ROBOT_ROLES: dict[str, topics.Topic] = {
    "pool": topics.POOL,
    "schedule": topics.SCHEDULE,
    "state": topics.STATE,
    "pose": topics.NAV_POSE,
    "events": topics.EVENTS,
    "decisions": topics.DECISIONS,
    "world": topics.WORLD,
    "logs": topics.LOG,  # each peer's log lines
}


ALIVE = watches()  # alive: every peer's token
USER = asks(topics.USER_SERVICE)  # user: submit, cancel, history
# snapshot: the robot's (or the fleet's) pool on srv/pool, which only reads: the dashboard may
# not ask srv/tasks, whose add and cancel would bypass the user layer (docs/security.md)
SNAPSHOT = asks(topics.POOL_SERVICE)


@functools.cache
def robot_snapshot(robot: str) -> Use[GetSnapshot, Snapshot]:
    """A fleet robot's ``srv/pool`` (role ``<robot>.snapshot``): a use of its own, the same for the
    config that declares it and the layer that asks it (the link finds a role by its use)."""
    return asks(topics.POOL_SERVICE)


class DashboardConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    ROLES = {
        **{role: subscribes(topic) for role, topic in ROBOT_ROLES.items()},
        "status": subscribes(topics.STATUS),
        "assignments": subscribes(topics.ASSIGNMENTS),
        "alive": ALIVE,
        "user": USER,
        "snapshot": SNAPSHOT,
    }
    robots: list[Name] = []  # a fleet's robots (their srv/pool is asked for snapshots); [] one robot
    map: str = "office"
    catalog: str = "default"
    http_host: str = "127.0.0.1"  # loopback unless told otherwise (docs/dashboard.md)
    http_port: Annotated[int, msgspec.Meta(ge=0, le=65535)] = 8470
    token: str = ""  # required of every HTTP request when set; needed to listen beyond loopback
    # the building's time of day at mission time 0, HH:MM[:SS], in place of the deployment's
    # (its timezone and mission_start, which every peer's config carries); "" the deployment's
    day_start: str = ""
    ask_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=120)] = 10.0
    # a deployment that starts it as a peer has its own session: say where the page is
    announce: bool = True

    def roles(self) -> dict[str, tuple[Use, str]]:
        """Its own roles, and for a fleet each robot's ``srv/pool`` (``<robot>.snapshot``): their snapshots."""
        own = super().roles()
        for robot in self.robots:
            use = robot_snapshot(robot)
            own[f"{robot}.snapshot"] = (use, use.default(Keys(robot)))
        return own


def page_clock(epoch: float, speed: float, timezone: str, start: str) -> Clock:
    """The page's clock: the building's day from its ``timezone`` and what mission time 0 stands
    for (``start``: HH:MM[:SS] or ISO 8601; "" the epoch), as runtime/timeofday.py reads them."""
    try:
        day = mission_day(epoch, speed, timezone, start)
    except TimeError as exc:
        raise ValueError(f"the dashboard's day: {exc}") from None
    at = day.at(0)
    since_midnight = at.hour * 3600 + at.minute * 60 + at.second + at.microsecond / 1e6
    return Clock(epoch=epoch, speed=speed, day_start_s=since_midnight, timezone=day.timezone, origin=day.origin)


def is_loopback(host: str) -> bool:
    return host in ("localhost", "::1") or host.startswith("127.")


class Dashboard(Layer):
    Config = DashboardConfig

    def __init__(self, link: Link, config: DashboardConfig) -> None:
        super().__init__(link, config)
        from .server import WebServer
        from .web import Hub, make_app

        if not is_loopback(config.http_host) and not config.token:
            raise ValueError(
                f"the dashboard would listen on {config.http_host} with no token: give --token "
                "(every request must then carry it), or listen on loopback"
            )
        self.lock = threading.Lock()
        building = find_map(config.map)
        self._layout: Layout = layout(building)
        self._form: Form = form_of(find_catalog(config.catalog), building)
        self.board = Board(config.robot, list(config.robots), Clock(epoch=0.0, speed=config.speed, day_start_s=0.0), self._layout)
        # whose snapshot to ask on which role: the namespace people address, and a fleet's robots
        self.snapshot_roles: dict[str, Use[GetSnapshot, Snapshot]] = {
            config.robot: SNAPSHOT, **{r: robot_snapshot(r) for r in config.robots}}
        asked: list[Use[Any, Any]] = [USER, *self.snapshot_roles.values()]
        for role in asked:
            link.asker(role)  # declared now, on this thread: the web threads then only ask
        # each role's values onto the board, typed by its topic (a Use finds its role by its topic)
        b = self.board
        link.receive(subscribes(topics.POOL), self._taking(b.take_pool))
        link.receive(subscribes(topics.SCHEDULE), self._taking(b.take_schedule))
        link.receive(subscribes(topics.STATE), self._taking(b.take_state))
        link.receive(subscribes(topics.NAV_POSE), self._taking(b.take_pose))
        link.receive(subscribes(topics.EVENTS), self._taking(b.take_event))
        link.receive(subscribes(topics.DECISIONS), self._taking(b.take_decision))
        link.receive(subscribes(topics.WORLD), self._taking(b.take_world))
        link.receive(subscribes(topics.LOG), self._taking(b.take_log))
        link.receive(subscribes(topics.STATUS), self._taking(b.take_status))
        link.receive(subscribes(topics.ASSIGNMENTS), self._on_assignment)
        link.watch(ALIVE, self._on_alive)
        self.hub = Hub()
        self.web = WebServer(make_app(self, self.hub, config.token), config.http_host, config.http_port)
        self.web.start()  # before the token: once the layer is alive, its page is served
        if config.announce:
            print(f"dashboard: {self.web.url}", flush=True)
        log.info("serving %s for %s", self.web.url, ", ".join(self.snapshot_roles))

    # -- what it hears (main loop) -------------------------------------------------
    def _taking(self, take: Callable[[str, M], None]) -> Callable[[M, zenoh.Sample], None]:
        """A robot role's handler: each value onto the board, for the robot whose namespace it came in."""

        def handle(value: M, sample: zenoh.Sample) -> None:
            robot = str(sample.key_expr).split("/")[1]
            with self.lock:
                take(robot, value)

        return handle

    def _on_assignment(self, assignment: Assignment, sample: zenoh.Sample) -> None:
        with self.lock:
            self.board.take_assignment(assignment)

    def _on_alive(self, present: bool, key: str) -> None:
        parts = key.split("/")
        if len(parts) != 4:
            return
        robot, peer = parts[1], parts[3]
        with self.lock:
            self.board.take_alive(robot, peer, present, int(self.link.now()))
        holder = "user" if robot == self.config.robot and self.board.fleet else "task"  # a fleet's pool: its layer
        if present and peer == holder and robot in self.snapshot_roles:
            self._ask_snapshot(robot)  # (back) up: what it holds, at once
        if present and peer == "user" and robot == self.config.robot:
            self._ask_history()  # the requests it refused, whole: no pool, hence no snapshot, holds them

    def _ask_snapshot(self, robot: str) -> None:
        """Ask ``robot``'s snapshot; the board takes it on the main loop when it comes."""

        def then(reply: Any) -> None:
            if isinstance(reply, Snapshot):
                with self.lock:
                    self.board.take_snapshot(robot, reply)
                return
            errors = reply.errors if isinstance(reply, Rejected) else [reply] if isinstance(reply, Error) else []
            what = "; ".join(f"{e.detail} [{e.code}]" for e in errors) or f"a {type(reply).__name__}"
            log.warning("no snapshot from %s: %s", robot, what)

        self.link.ask(self.snapshot_roles[robot], GetSnapshot(), self.config.ask_timeout_s, then)

    def _ask_history(self) -> None:
        """Ask the user layer (or the fleet) for the requests it refused; the board takes them."""

        def then(reply: Any) -> None:
            if isinstance(reply, History):
                with self.lock:
                    self.board.take_history(self.config.robot, list(reply.rejected))
                return
            log.warning("no history of refused requests from %s: %s", self.link.key(USER), reply)

        self.link.ask(USER, GetHistory(), self.config.ask_timeout_s, then)

    # -- the layer's life -----------------------------------------------------------
    def start(self, now: float) -> None:
        clock = self.link.rt.clock
        assert clock is not None
        c = self.config
        self.board.clock = page_clock(clock.epoch, clock.speed, c.timezone, c.day_start or c.mission_start)
        # the snapshots are asked when the tokens of those holding the pools are seen (_on_alive):
        # the watch reports those already up, and each one that comes back after a restart

    def tick(self, now: float) -> None:
        with self.lock:
            update = self.board.update()
        if update is not None:
            self.hub.publish('{"kind":"update","update":' + encode(update).decode() + "}")

    def close(self) -> None:
        self.web.stop()

    # -- the Desk the web side uses (its threads) ----------------------------------
    def view(self) -> View:
        with self.lock:
            return self.board.view()

    def view_json(self) -> bytes:
        with self.lock:
            return encode(self.board.view())

    def layout(self) -> Layout | None:
        return self._layout

    def form(self) -> Form | None:
        return self._form

    def day(self) -> MissionDay | None:
        with self.lock:
            return self.board.clock.day

    def now_s(self) -> int:
        return int(self.link.now())

    @property
    def ask_timeout_s(self) -> float:
        return float(self.config.ask_timeout_s)

    def submit(self, request: TaskRequest, done: Answered, request_id: str | None = None) -> None:
        # the dashboard is the client the quotas count: its identity (its certificate's name)
        self._ask_user(Submit(request=request, request_id=request_id, client=self.config.name), done)

    def cancel(self, task_id: str, reason: str, done: Answered) -> None:
        with self.lock:
            known = task_id in self.board.tasks
        if not known:  # the user layer would say so too, after a round trip; say it with the place
            where = f"/api/tasks/{task_id}"
            done(Rejected(errors=[Error(code="unknown_task", detail=f"no task {task_id!r} here", where=where)]))
            return
        self._ask_user(Cancel(task_id=task_id, reason=reason), done)

    def _ask_user(self, request: Submit | Cancel, done: Answered) -> None:
        """Ask the user layer (from a web thread); ``done(reply)`` runs on the main loop."""

        def then(reply: Any) -> None:
            if isinstance(request, Submit) and older_peer_refused(reply, SUBMIT_FIELDS):
                # a user layer of 0.2.0 or earlier: the submit again without what it does not know
                log.warning("the user layer is of Opportune %s: submitted without a request id", EARLIER)
                self.link.ask(USER, Submit(request=request.request), self.config.ask_timeout_s, then)
                return
            if isinstance(reply, Accepted | Rejected):
                done(reply)
            elif isinstance(reply, Error):  # unavailable, no_answer, ...: said as the wire's refusal
                done(Rejected(errors=[reply]))
            else:
                done(Rejected(errors=[Error(code="bad_reply", detail=f"unexpected {type(reply).__name__}",
                                            where=self.link.key(USER))]))  # fmt: skip

        self.link.ask(USER, request, self.config.ask_timeout_s, then)


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, Dashboard, "dashboard")


if __name__ == "__main__":
    sys.exit(main())
