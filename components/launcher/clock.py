"""The mission clock of a launch: picked once every peer is ready, shared over hosts.

On one machine the launcher picks the epoch (now) once its peers are ready.
Over several hosts (docs/multihost.md) one launcher owns the clock (the host
with ``clock = true``, else the first): it waits until every peer of every
host is visible, picks the epoch and answers it on ``srv/clock``; the others
ask there until it comes, and estimate how far the owner's wall clock is from
theirs as NTP does (of a few round trips, the shortest bounds the offset
best).  Every host's launcher answers once it has the clock, so a host that
starts again mid-mission (the owner too) joins the running mission.
``--epoch`` gives every launcher the epoch instead.

Every launcher, on one machine too, answers ``srv/clock`` in each namespace of
its deployment (a fleet's robots' too) with the clock and the building's day:
its time zone and the moment mission time 0 stands for.  The owner works the
day out from the deployment file; the other hosts take the owner's, so every
host says the same times of day whatever its machine's zone.  A client that
has no state file of the deployment asks it there (``opportune status
--connect ...`` on another machine, a dashboard, ``observe``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import zenoh

from opportune.components.runtime.clock import MissionClock
from opportune.components.runtime.timeofday import MissionDay, TimeError, zone
from opportune.components.runtime.wire import Answerer, Asker
from opportune.schemas import topics
from opportune.schemas.clock import ClockStart, GetClock
from opportune.schemas.codec import DecodeError
from opportune.schemas.common import Error
from opportune.schemas.keys import Keys

from .deployment import Deployment
from .failures import LaunchError
from .supervisor import label_of

LOCAL = "local"  # the host a launcher of a deployment on one machine answers as
CLOCK_ASK_S = 0.2  # how often a launcher that does not own the clock asks for it
CLOCK_SAMPLES = 5  # round trips to the clock's owner, to estimate the offset of its wall clock


def owns_clock(deployment: Deployment, host: str | None, epoch: float | None) -> bool:
    """Whether the launcher of ``host`` picks the epoch: on one machine, or the clock's host (no --epoch)."""
    return epoch is None and host in (None, deployment.clock_host)


class ClockService:
    """Picks, asks for and answers one launch's mission clock."""

    def __init__(
        self,
        session: zenoh.Session,
        deployment: Deployment,
        *,
        robot: str,
        host: str | None,
        speed: float,
        epoch: float | None,
        ready_timeout_s: float,
        connect: Sequence[str],
        local: set[str],
        still_starting: Callable[[], None],
    ) -> None:
        self.session = session
        self.deployment = deployment
        self.robot = robot
        self.keys = Keys(robot)
        self.host = host  # None: every peer on this machine
        self.speed = speed
        self.epoch = epoch  # given (--epoch), else picked or asked for
        self.ready_timeout_s = ready_timeout_s
        self.connect = list(connect)
        self.local = local  # the labels of this launcher's own peers
        self.still_starting = still_starting  # raises a LaunchError if a peer of ours exited, or on a signal
        self.offset_s = 0.0  # how far the owner's wall clock is ahead of this host's (estimated)
        self.round_trip_s = 0.0  # ... from a round trip this long (the estimate's error is below half)
        self.told: ClockStart | None = None  # the owner's answer (another host's launcher), its day with it
        self._services: list[zenoh.Queryable] = []  # srv/clock, in each namespace of the deployment
        self._asker: Asker[ClockStart] | None = None

    @property
    def owns(self) -> bool:
        return owns_clock(self.deployment, self.host, self.epoch)

    def start(self) -> MissionClock:
        """The mission clock, once the deployment is ready (every host's, over hosts)."""
        if self.epoch is not None:
            clock = MissionClock(self.epoch, self.speed)
        elif not self.owns:
            clock = self._ask()
        elif self.host is not None and self._sample() is not None:
            # The mission is running already (this host's launcher was restarted):
            # go on with its clock, which every other host's launcher answers.
            clock = self._ask()
        else:
            self._wait_others()
            clock = MissionClock(time.time(), self.speed)
        return clock

    def day(self, clock: MissionClock) -> MissionDay:
        """The building's day: the owner's, as it answered (another host), else from the file."""
        told = self.told
        if told is not None and told.timezone and told.origin:
            try:
                zone(told.timezone)
                return MissionDay(origin=told.origin, timezone=told.timezone, speed=clock.speed, stated=told.stated)
            except TimeError:  # a zone this machine does not know: its own file's day, said in its log
                pass
        return self.deployment.day(clock.epoch, clock.speed)

    def close(self) -> None:
        for service in self._services:
            service.undeclare()
        self._services = []
        if self._asker is not None:
            self._asker.close()
            self._asker = None

    def namespaces(self) -> list[str]:
        """The deployment's own namespace, and each robot's its peers name (a fleet's)."""
        return list(dict.fromkeys([self.robot, *(p.robot for p in self.deployment.file.peers if p.robot)]))

    # -- every launcher, once the clock runs ------------------------------------------
    def answer(self, clock: MissionClock, day: MissionDay) -> None:
        """Answer ``srv/clock`` in every namespace of the deployment with the clock and the day."""
        host = self.host or LOCAL
        for robot in self.namespaces():
            answerer = Answerer(Keys(robot).of(topics.CLOCK_SERVICE), topics.CLOCK_SERVICE)
            self._services.append(self.session.declare_queryable(answerer.key, _answering(answerer, clock, day, host)))

    def _wait_others(self) -> None:
        """The owner waits until the peers of every other host are visible (in every
        namespace the file uses: a fleet's robots are spread over hosts too)."""
        others = {p.label for p in self.deployment.file.peers} - self.local
        deadline = time.monotonic() + self.ready_timeout_s
        while others:
            for robot in self.namespaces():
                for reply in self.session.liveliness().get(Keys(robot).alive(), timeout=1.0):
                    if reply.ok is not None:
                        others.discard(label_of(str(reply.ok.key_expr), self.robot))
            if not others:
                return
            self.still_starting()
            if time.monotonic() > deadline:
                hosts = sorted({p.host or "" for p in self.deployment.file.peers if p.label in others})
                raise LaunchError(
                    f"not ready after {self.ready_timeout_s:.0f} s on the other hosts: {', '.join(sorted(others))} "
                    f"(hosts {', '.join(hosts)}: are their launchers up and connected to {', '.join(self.connect)}?)"
                )
            time.sleep(CLOCK_ASK_S)

    # -- the others ----------------------------------------------------------------
    def _ask(self) -> MissionClock:
        """Ask until the owner (or, once the mission runs, any host) answers."""
        owner = self.deployment.clock_host
        deadline = time.monotonic() + self.ready_timeout_s
        while (first := self._sample()) is None:
            self.still_starting()
            if time.monotonic() > deadline:
                raise LaunchError(
                    f"no mission clock from host {owner} after {self.ready_timeout_s:.0f} s: is its launcher "
                    f"up, and are both connected to the router ({', '.join(self.connect) or 'no connect'})?"
                )
            time.sleep(CLOCK_ASK_S)
        start = first[0]
        self.told = start
        if start.speed != self.speed:
            raise LaunchError(
                f"this host's clock runs at x{self.speed:g}, the clock's owner {start.host} at "
                f"x{start.speed:g}: start every host with the same --speed"
            )
        # the owner answered somewhere within the round trip, taken as its middle
        samples = [first, *(s for s in (self._sample() for _ in range(CLOCK_SAMPLES - 1)) if s)]
        _, round_trip_s, offset = min(samples, key=lambda sample: sample[1])
        self.offset_s = offset
        self.round_trip_s = round_trip_s
        return MissionClock(start.epoch - offset, start.speed)

    def _sample(self) -> tuple[ClockStart, float, float] | None:
        """One answer of the clock's owner: (it, the round trip, the owner's clock minus ours)."""
        if self._asker is None:
            self._asker = Asker(self.session, self.keys.of(topics.CLOCK_SERVICE), topics.CLOCK_SERVICE)
        asked_at = time.time()
        start = self._asker.ask(GetClock(), 1.0)
        heard_at = time.time()
        if isinstance(start, Error):
            if start.code == "bad_reply":
                raise LaunchError(f"a bad mission clock from host {self.deployment.clock_host}: {start.detail}")
            return None
        return start, heard_at - asked_at, start.answered_at - (asked_at + heard_at) / 2


def _answering(answerer: Answerer, clock: MissionClock, day: MissionDay, host: str) -> Callable[[zenoh.Query], None]:
    def answer(query: zenoh.Query) -> None:  # a few microseconds of work: fine in a callback
        if query.payload is not None:  # an empty query asks as well as a GetClock
            try:
                answerer.request(query)
            except DecodeError as exc:
                answerer.reply_error(query, exc.error)
                return
        told = ClockStart(epoch=clock.epoch, speed=clock.speed, host=host, answered_at=time.time(),
                          timezone=day.timezone, origin=day.origin, stated=day.stated)  # fmt: skip
        answerer.reply(query, told)

    return answer
