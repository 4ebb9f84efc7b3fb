"""The peer main loop: Zenoh callbacks feed one queue, one thread does the work.

docs/zenoh.md: a callback must do no blocking work and no Zenoh calls, a session
must be closed for the process to exit, and a liveliness token declared last
is the readiness signal.  So a peer here:

1. opens its session in a ``with`` block, with SIGINT and SIGTERM turned into
   a stop flag that the loop checks (the session then closes normally);
2. declares its subscribers and queryables, whose callbacks only ``put`` the
   sample or query on the queue with the handler that takes it
   (:meth:`Runtime.enqueue`: the handler itself, typed by what it takes, never a
   kind's name to look up);
3. declares its liveliness token ``alive/<name>`` last, and says "ready"; from
   then on it answers which peers it hears (``srv/heard/<name>``,
   :mod:`.presence`), while it waits for the epoch too;
4. learns the mission epoch (from its config, or one line on stdin from the
   launcher once every peer is ready), then runs the loop: handle each queued
   item on the main thread, call ``tick`` at a steady rate.

An exception while handling one item is logged with its traceback and counted;
the peer goes on (a query gets an error reply from the peer's own handler).
An input refused as malformed or invalid is logged and counted too
(:meth:`Runtime.reject`); both counts are in the peer's last log line.
Its log lines also go on ``data/log`` (:mod:`.wirelog`: kept by a handler,
published by the loop at each tick, a few a second at most).
"""

from __future__ import annotations

import logging
import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol, TypeVar

import zenoh

from opportune.components.errors import InputError, ListenError
from opportune.schemas import topics
from opportune.schemas.keys import Keys

from . import memory
from .clock import MissionClock, format_mission
from .config import PeerConfig, parse_config
from .presence import Presence
from .session import open_session
from .signals import StopFlag, stacks_on_request, stop_on_signals
from .wire import Outlet
from .wirelog import WireLog

C = TypeVar("C", bound=PeerConfig)
log = logging.getLogger("opportune.peer")


# What the main loop runs: an input's own handler, with the input (a sample, a query, a
# worker's result), each handed over by the callback that received it.
Work = tuple[Callable[[Any], None], Any]


class Handler(Protocol):
    def handle(self, handler: Callable[[Any], None], item: Any) -> None:
        """Run ``handler(item)`` on the main loop (a peer may do something first: start)."""
        ...

    def tick(self) -> None: ...


class Runtime:
    """What a peer's Zenoh module gets: its session, keys, clock and queue."""

    def __init__(self, config: PeerConfig, session: zenoh.Session, stop: StopFlag) -> None:
        self.config = config
        self.session = session
        self.keys = Keys(config.robot)
        self.stop = stop
        self.queue: queue.Queue[Work] = queue.Queue()
        self.clock: MissionClock | None = None
        self.wire_log: WireLog | None = None  # its log lines on data/log, published by the loop
        self.log_outlet: Outlet | None = None
        self.presence: Presence | None = None  # the peers it hears, answered on srv/heard/<name>
        # key expressions it reads that may lie outside its own robot's namespace (Link.watch's
        # tokens, a recorder's keys and tokens): one that does makes it a peer whose work spans
        # the robots, whose presence says whom it hears in every robot's namespace (presence.py)
        self.reads: list[str] = []
        self.errors = 0  # items whose handling raised
        self.rejected = 0  # inputs refused as malformed or invalid (logged; a query is also answered)

    def reject(self, what: str, detail: object) -> None:
        """An input refused: logged and counted, so bad traffic shows in the log and the stop line."""
        self.rejected += 1
        log.warning("rejected %s (%d so far): %s", what, self.rejected, detail)

    def enqueue(self, handler: Callable[[Any], None]) -> Callable[[Any], None]:
        """A Zenoh callback that only hands its argument to the main loop, where ``handler`` takes it."""

        def callback(item: Any) -> None:
            self.queue.put((handler, item))

        return callback

    def now_s(self) -> int:
        if self.clock is None:
            return 0
        return self.clock.now_s()


def setup_logging(config: PeerConfig, clock_of: Callable[[], MissionClock | None]) -> None:
    """Log lines carry mission time; the launcher prefixes them with the peer's name."""

    class MissionTime(logging.Filter):
        def filter(self, record: logging.LogRecord) -> bool:
            clock = clock_of()
            record.mission = format_mission(clock.now()) if clock else "-:--"
            return True

    handler = logging.StreamHandler(sys.stderr)
    handler.addFilter(MissionTime())
    handler.setFormatter(logging.Formatter("%(mission)s %(levelname)s %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(config.log_level)


def _epoch_from_stdin(rt: Runtime) -> float | None:
    """Wait for the launcher's epoch line (a float); None if told to stop first."""
    box: queue.Queue[str] = queue.Queue()

    def read() -> None:  # a daemon thread: a blocked readline must not keep us alive
        box.put(sys.stdin.readline())

    threading.Thread(target=read, name="epoch", daemon=True).start()
    while not rt.stop.is_set():
        if rt.presence is not None:  # the launcher asks what we hear before it sends the epoch
            rt.presence.answer()
        try:
            line = box.get(timeout=0.05)
        except queue.Empty:
            continue
        if not line:
            log.error("stdin closed before the mission epoch arrived; stopping")
            return None
        try:
            return float(line)
        except ValueError:
            log.error("expected the mission epoch (a wall time) on stdin, got %r; stopping", line.strip())
            return None
    return None


def serve(
    argv: list[str] | None,
    kind: type[C],
    prog: str,
    build: Callable[[Runtime, C], Handler],
    tick_s: float = 0.05,
) -> int:
    """Run one peer: parse its config, open its session, declare, loop until stopped."""
    try:
        config = parse_config(argv, kind, prog)
    except InputError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()  # its handler logs nothing (signals.py says why); the loop says it
    stacks_on_request()  # a launcher that gives up on our stop asks where we are before it kills us
    holder: list[Runtime] = []
    setup_logging(config, lambda: holder[0].clock if holder else None)
    try:
        tracing = memory.start_if_asked(config.name)  # a debug hook, off unless asked (runtime/memory.py)
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    parent = os.getppid()
    try:
        with open_session(
            config.zenoh,
            listen=config.listen,
            connect=config.connect,
            overrides=config.zenoh_overrides,
            credentials=config.credentials,
            identity=config.name,
            access_control=config.access_control,
        ) as session:
            rt = Runtime(config, session, stop)
            holder.append(rt)
            rt.wire_log = _wire_log(rt)
            try:
                peer = build(rt, config)
            except InputError as exc:
                log.error("cannot start: %s", exc)
                return 2
            except ListenError as exc:  # the dashboard's --http port taken: as a Zenoh port (below)
                log.error("cannot start: %s", exc)
                return 1
            spans = any(not key.startswith(f"{rt.keys.base}/") for key in rt.reads)
            rt.presence = Presence(session, rt.keys, config.name, every_robot=spans)
            token = session.liveliness().declare_token(rt.keys.alive(config.name))  # last: readiness
            log.info("ready as %s", rt.keys.alive(config.name))
            epoch = config.epoch if config.epoch is not None else _epoch_from_stdin(rt)
            if epoch is None:
                _say_stopping(stop)
                token.undeclare()
                rt.presence.close()
                return 0 if stop.is_set() else 1
            rt.clock = MissionClock(epoch, config.speed)
            _loop(rt, peer, tick_s, parent if config.watch_parent else None)
            _say_stopping(stop)
            token.undeclare()
            _publish_log(rt)  # what it said while stopping
            if rt.wire_log is not None:
                logging.getLogger().removeHandler(rt.wire_log)
            close = getattr(peer, "close", None)
            if close is not None:
                close()  # before the session closes: workers may still reply
            rt.presence.close()
            log.info("stopped (%d errors handled, %d inputs rejected)", rt.errors, rt.rejected)
            if tracing is not None:
                tracing.set()
    except InputError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    except zenoh.ZError as exc:  # the session could not open (a port in use, a bad endpoint)
        print(f"{prog}: Zenoh: {exc}", file=sys.stderr)
        return 1
    return 0


def _say_stopping(stop: StopFlag) -> None:
    if stop.heard is not None:
        log.info("got %s, stopping", stop.heard)


def _loop(rt: Runtime, peer: Handler, tick_s: float, parent: int | None) -> None:
    next_tick = time.monotonic()
    while not rt.stop.is_set():
        timeout = max(0.0, next_tick - time.monotonic())
        try:
            handler, item = rt.queue.get(timeout=min(timeout, 0.05))
        except queue.Empty:
            pass
        else:
            _guarded(rt, peer.handle, handler, item)
            # a query is answered when its last reference goes: the item, and the handler too (an
            # ask's answer comes with a handler that holds the query it will answer, so a handler
            # kept until the next input held a replied query open and its asker timed out)
            del handler, item
        if rt.presence is not None:
            rt.presence.answer()
        if time.monotonic() >= next_tick:
            _guarded(rt, peer.tick)
            _publish_log(rt)
            next_tick = time.monotonic() + tick_s
            if parent is not None and os.getppid() != parent:
                log.error("the launcher (pid %d) is gone; stopping", parent)
                rt.stop.set()


def _wire_log(rt: Runtime) -> WireLog | None:
    """The handler that keeps the peer's log lines for data/log (none with ``wire_log = "off"``)."""
    config = rt.config
    if config.wire_log == "off":
        return None
    handler = WireLog(config.name, rt.now_s, level=logging.getLevelName(config.wire_log),
                      rate=config.wire_log_rate, burst=max(1, round(4 * config.wire_log_rate)))  # fmt: skip
    rt.log_outlet = Outlet(rt.session, rt.keys.of(topics.LOG), topics.LOG)
    logging.getLogger().addHandler(handler)
    return handler


def _publish_log(rt: Runtime) -> None:
    if rt.wire_log is not None and rt.log_outlet is not None:
        try:
            rt.wire_log.publish(rt.log_outlet.put)
        except Exception as exc:  # the session closing under it: the console has every line anyway
            print(f"data/log: {exc}", file=sys.stderr)


def _guarded(rt: Runtime, fn: Callable[..., None], *args: Any) -> None:
    """``fn(*args)``; what it raises is logged and counted, and the loop goes on."""
    try:
        fn(*args)
    except Exception:
        rt.errors += 1
        what = args[0] if args else fn  # the input's handler, or tick
        log.exception("error in %s (error %d)", getattr(what, "__qualname__", what), rt.errors)
