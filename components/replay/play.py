"""``opportune replay``: a recording back onto Zenoh, at its own pace.

The pure part chooses what to send (:func:`select`) and when (:func:`due_wall`);
:func:`play` waits for each message's time -- ``wall0 + (log_time - log0) /
speed`` -- sleeping, then spinning the last 2 ms (docs/zenoh.md: p99 lateness
0.16 ms at 1 kHz), and hands it to a ``publish`` function.

``--replace PEER`` stands in for one peer: only the keys that peer publishes
(the topic table's rows it writes, :data:`PUBLISHES`) are sent, its liveliness token is
held, and the others run live (see :mod:`.commands`), so they cannot tell the
recording from the peer.  The time of each message is then its recorded
*mission* time on the live deployment's clock.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import msgspec
import zenoh

from opportune.components.recorder.channels import is_liveliness
from opportune.components.runtime.wire import Asker
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.common import Error
from opportune.schemas.keys import ROOT, Keys, split
from opportune.schemas.topics import PEERS, Topic

from .reading import Recording, RecordingError


def _publishes() -> dict[str, list[str]]:
    """What each peer publishes, after opportune/<robot>/: the table's rows it writes.  Not
    the log: one key carries every peer's lines, so a stand-in's would be all of them."""
    out: dict[str, list[str]] = {}
    for topic in topics.TOPICS:
        if topic.kind == "publication" and topic is not topics.LOG:
            for peer in topic.writers:
                if peer in PEERS and peer != "layer":
                    out.setdefault(peer, []).append(topic.pattern)
    return out


PUBLISHES: dict[str, list[str]] = _publishes()
# What a peer asked by query, as the asked peer recorded it: a stand-in asks it
# again, at its time (the user layer publishes each request it gets, since
# queries are not recorded; these include any other client's requests).
ASKS: dict[str, tuple[Topic, Topic]] = {"world": (topics.USER_REQUEST, topics.USER_SERVICE)}
SPIN_S = 0.002
log = logging.getLogger("opportune.replay")


@dataclass(frozen=True)
class Outgoing:
    topic: str  # the key to publish on (retargeted)
    schema: str | None
    data: bytes
    log_time_ns: int


def namespace_of(topic: str) -> str:
    """``opportune/<robot>/`` of a recorded key."""
    parts = topic.split("/", 2)
    return "/".join(parts[:2]) + "/" if len(parts) == 3 else ""


def _patterns(recording: Recording, keys: Sequence[str]) -> list[zenoh.KeyExpr]:
    """Key expressions; a relative one (``data/state``) is under the recorded robot's namespace."""
    base = f"{Keys(recording.robot).base}/" if recording.robot else ""
    out = []
    for k in keys:
        full = k if k.startswith(f"{ROOT}/") or not base else base + k
        try:
            out.append(zenoh.KeyExpr(full))
        except zenoh.ZError as exc:
            raise RecordingError(
                Error(code="bad_key_expression", detail=str(exc), where=f"--keys {k}")
            ) from None
    return out


def select(
    recording: Recording,
    keys: Sequence[str] = (),
    robot: str | None = None,
    replace: str | None = None,
) -> list[Outgoing]:
    """The messages to publish, in log-time order: ``keys`` (key expressions) or
    the replaced peer's keys, every namespace retargeted to ``robot``.  Liveliness
    records are never published as messages (``--replace`` holds a token instead)."""
    if replace is not None:
        if replace not in PUBLISHES:
            known = ", ".join(sorted(PUBLISHES))
            raise RecordingError(
                Error(
                    code="cannot_replace",
                    detail=f"peer {replace!r} publishes nothing a recording holds (the scheduler only answers "
                    f"queries, which are not recorded); one of: {known}",
                    where="--replace",
                )
            )
        keys = [*keys, *PUBLISHES[replace]] + ([ASKS[replace][0].pattern] if replace in ASKS else [])
    patterns = _patterns(recording, keys)
    out = []
    for m in recording.messages:
        if is_liveliness(m.topic):
            continue
        if patterns and not any(p.intersects(zenoh.KeyExpr(m.topic)) for p in patterns):
            continue
        data = retarget_payload(m.data, m.topic, robot)
        out.append(Outgoing(topic=retarget(m.topic, robot), schema=m.schema, data=data, log_time_ns=m.log_time_ns))
    return out


def retarget_payload(data: bytes, topic: str, robot: str | None) -> bytes:
    """A payload that names its robot (a state, a pool, a schedule) names the new
    one, so that what listens on the new namespace sees a consistent message."""
    parts = topic.split("/", 2)
    if robot is None or len(parts) < 2 or parts[0] != "opportune" or b'"robot"' not in data:
        return data
    try:
        value = msgspec.json.decode(data)
    except msgspec.DecodeError:
        return data  # recorded as it came; replayed as it was
    if not isinstance(value, dict) or value.get("robot") != parts[1]:
        return data
    value["robot"] = robot
    return msgspec.json.encode(value)


def retarget(topic: str, robot: str | None) -> str:
    if robot is None:
        return topic
    rest = split(topic)
    return topic if rest is None else f"{Keys(robot).base}/{rest[1]}"


def due_wall(log_time_ns: int, log0_ns: int, wall0: float, speed: float) -> float:
    """When (``time.time()``) a message recorded at ``log_time_ns`` is due."""
    return wall0 + (log_time_ns - log0_ns) / 1e9 / speed


def wait_until(
    wall: float,
    stop: Callable[[], bool] = lambda: False,
    *,
    now: Callable[[], float] = time.time,
    sleep: Callable[[float], None] = time.sleep,
) -> bool:
    """Sleep until ``wall``, then spin the last few ms; False when told to stop.
    (``now`` and ``sleep`` are the wall clock's; a test gives a clock of its own.)"""
    while True:
        left = wall - now()
        if stop():
            return False
        if left <= 0:
            return True
        if left > SPIN_S:
            sleep(min(left - SPIN_S, 0.1))  # wake now and then to see a stop


def play(
    messages: Sequence[Outgoing],
    publish: Callable[[Outgoing], None],
    *,
    log0_ns: int,
    wall0: float,
    speed: float = 1.0,
    stop: Callable[[], bool] = lambda: False,
    progress: Callable[[int, Outgoing], None] | None = None,
    hold: Callable[[Outgoing], float] | None = None,
    now: Callable[[], float] = time.time,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Publish each message at its time; the number published.

    ``hold(m)`` may keep a due message back until what caused it has happened
    live (it returns the seconds it waited); everything after it moves by as
    much, so the recorded intervals stay as recorded.  ``now`` and ``sleep``
    are the wall clock's (a test gives a clock of its own)."""
    sent = 0
    for m in messages:
        if not wait_until(due_wall(m.log_time_ns, log0_ns, wall0, speed), stop, now=now, sleep=sleep):
            break
        if hold is not None:
            wall0 += hold(m)
        publish(m)
        sent += 1
        if progress is not None:
            progress(sent, m)
    return sent


def mission_log0(recording: Recording) -> int:
    """The log time of mission time 0 of the recorded run (``--replace`` aligns on it)."""
    clock = recording.clock()
    if clock is None:
        raise RecordingError(
            Error(
                code="no_clock",
                detail="the recording has no mission clock (it stopped before the deployment was ready)",
                where=str(recording.path),
            )
        )
    return int(clock[0] * 1e9)


def publisher(session: zenoh.Session) -> Callable[[Outgoing], None]:
    """Publish as the peers do: JSON, the schema named in the encoding."""
    encodings: dict[str | None, zenoh.Encoding] = {}

    def publish(m: Outgoing) -> None:
        enc = encodings.get(m.schema)
        if enc is None:
            enc = zenoh.Encoding("application/json")
            if m.schema:
                enc = enc.with_schema(m.schema)
            encodings[m.schema] = enc
        session.put(m.topic, m.data, encoding=enc)

    return publish


def stand_in_publisher(
    session: zenoh.Session, peer: str, timeout_s: float = 10.0
) -> Callable[[Outgoing], None]:
    """Publish as ``peer``; what it asked by query (:data:`ASKS`) is asked again, waiting for the answer."""
    publish = publisher(session)
    asked = ASKS.get(peer)
    if asked is None:
        return publish
    recorded, service = asked
    askers: dict[str, Asker[Any]] = {}  # one a namespace the recording holds

    def send(m: Outgoing) -> None:
        rest = split(m.topic)
        if rest is None or not recorded.matches(rest[1]):
            publish(m)
            return
        asker = askers.get(rest[0])
        if asker is None:
            asker = askers[rest[0]] = Asker(session, Keys(rest[0]).of(service), service)
        try:
            request = decode(m.data, service.message)
        except DecodeError as exc:  # the recorder checked it against its schema, so only a changed type
            log.warning("a recorded %s is no %s now, not asked again: %s", recorded.name, service.schema, exc)
            return
        # the answer changes nothing here: the live peers publish what follows from it
        answer = asker.ask(request, timeout_s)
        if isinstance(answer, Error):
            log.warning("asking %s again: %s [%s]", asker.key, answer.detail, answer.code)

    return send
