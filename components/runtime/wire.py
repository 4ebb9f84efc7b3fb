"""Talking on the wire: a declared publisher per topic, one way to ask, one way to answer.

Every peer, the fleet and the command line go through these three, so the
encoding, the decoding and the failures are the same everywhere:

- :class:`Outlet` publishes typed values on one topic's key; the Zenoh
  publisher and its encoding (``application/json;<schema>``) are declared
  once, not rebuilt per put.
- :class:`Asker` asks one queryable: a declared querier, a typed request, and
  the typed reply or one :class:`~opportune.schemas.common.Error` whose code is
  one of four: ``unavailable`` (nobody serves the key within the time),
  ``no_answer`` (asked, and no reply within the time), ``bad_reply`` (a reply
  that does not decode as the topic's reply type) and ``error_reply`` (an
  error reply that is not an ``Error``); an ``Error`` the other side sent is
  returned as it came.  :meth:`Asker.ask_then` never blocks: the answer goes
  to a callback (a layer hands it to its main loop), so no peer's main loop
  waits on another peer; :meth:`Asker.ask` blocks, for worker threads and
  short-lived clients.
- :class:`Answerer` is the one decoding path of every query: total decoding
  (:func:`opportune.schemas.codec.decode`), typed replies, error replies.

The rule of docs/zenoh.md holds here: the callbacks do no blocking work and make no
Zenoh call but a reply; deadlines are kept by one timer thread for all asks.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import msgspec
import zenoh

from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error
from opportune.schemas.keys import fill
from opportune.schemas.topics import Topic
from opportune.schemas.version import ATTACHMENT, EARLIER, between, version_of

log = logging.getLogger("opportune.wire")
JSON = "application/json"
R = TypeVar("R")

# A querier's own timeout; each ask keeps its own, shorter deadline by cancelling.
_QUERIER_TIMEOUT_S = 3600.0


def encoding(schema: str) -> zenoh.Encoding:
    """The encoding every Opportune payload carries: JSON, its schema named."""
    return zenoh.Encoding(JSON).with_schema(schema) if schema else zenoh.Encoding(JSON)


class Outlet:
    """Typed values onto one topic's key (a ``*`` in it filled at each put)."""

    # A key with a ``*`` (data/status/*) gets a publisher per filled key, the
    # most recent ones kept: statuses of the tasks under way, not of every task ever.
    KEEP = 256

    def __init__(self, session: zenoh.Session, key: str, topic: Topic) -> None:
        self.session, self.key, self.topic = session, key, topic
        self.encoding = encoding(topic.schema)
        self.wild = "*" in key.split("/")
        self._publishers: OrderedDict[str, zenoh.Publisher] = OrderedDict()
        self.sent = 0

    def _publisher(self, key: str) -> zenoh.Publisher:
        publisher = self._publishers.get(key)
        if publisher is None:
            publisher = self.session.declare_publisher(key, encoding=self.encoding)
            self._publishers[key] = publisher
            if len(self._publishers) > self.KEEP:
                _, old = self._publishers.popitem(last=False)
                old.undeclare()
        else:
            self._publishers.move_to_end(key)
        return publisher

    def put(self, value: Any, *chunks: str) -> None:
        key = fill(self.key, chunks) if chunks else self.key
        self._publisher(key).put(encode(value), attachment=ATTACHMENT)  # the wire says its version
        self.sent += 1

    def close(self) -> None:
        for publisher in self._publishers.values():
            publisher.undeclare()
        self._publishers.clear()


class _Deadlines:
    """One daemon thread that runs callbacks when their time comes (every ask's timeout)."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, Callable[[], None]]] = []
        self._order = itertools.count()
        self._wake = threading.Condition()
        self._thread: threading.Thread | None = None

    def at(self, when: float, action: Callable[[], None]) -> None:
        with self._wake:
            heapq.heappush(self._heap, (when, next(self._order), action))
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="deadlines", daemon=True)
                self._thread.start()
            self._wake.notify()

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._heap or self._heap[0][0] > time.monotonic():
                    self._wake.wait(timeout=None if not self._heap else self._heap[0][0] - time.monotonic())
                _, _, action = heapq.heappop(self._heap)
            try:
                action()
            except Exception:  # a callback's bug must not stop every other ask's deadline
                log.exception("a deadline's action failed")


DEADLINES = _Deadlines()


def _ignore(result: object) -> None:
    pass


class _Ask(Generic[R]):
    """One ask in flight: resolved exactly once, by a reply, the end of the query or its deadline."""

    def __init__(self, asker: Asker[R], done: Callable[[R | Error], None], deadline: float) -> None:
        self.asker, self.done, self.deadline = asker, done, deadline
        self.lock = threading.Lock()
        self.over = False
        self.sent = False
        self.cancel = zenoh.CancellationToken()
        self.started = time.monotonic()

    def resolve(self, result: R | Error) -> None:
        with self.lock:
            if self.over:
                return
            self.over = True
        done, self.done = self.done, _ignore  # let go of what ``done`` holds (a query to reply to) at once
        try:
            done(result)
        except Exception:
            log.exception("handling the answer of %s failed", self.asker.key)

    # -- Zenoh's callbacks (threads of its own) ----------------------------------
    def on_reply(self, reply: zenoh.Reply) -> None:
        self.resolve(self.asker.read(reply))

    def on_end(self) -> None:
        self.resolve(self.asker.error("no_answer", f"no answer within {self.asker.waited(self)}"))

    # -- the deadline thread --------------------------------------------------------
    def expire(self) -> None:
        if self.sent:
            self.cancel.cancel()  # on_end follows: no_answer
        else:
            self.resolve(self.asker.error("unavailable", f"nothing serves it within {self.asker.waited(self)}"))


class Asker(Generic[R]):
    """Asks one queryable (a topic's key): a typed request, the typed reply or an :class:`Error`."""

    def __init__(self, session: zenoh.Session, key: str, topic: Topic, reply_type: Any = None) -> None:
        if topic.kind != "queryable":
            raise ValueError(f"{topic.name} is a {topic.kind}, not a queryable: nothing to ask")
        self.session, self.key, self.topic = session, key, topic
        self.reply_type = reply_type if reply_type is not None else topic.reply
        self.encoding = encoding(topic.schema)
        # No consolidation: a reply is handed over when it arrives, not held until the
        # query's end (which comes only when the answering side lets go of the query).
        self.querier = session.declare_querier(
            key, timeout=_QUERIER_TIMEOUT_S, consolidation=zenoh.ConsolidationMode.NONE
        )
        self._waiting: list[tuple[_Ask[R], bytes]] = []  # asks held until something serves the key
        self._lock = threading.Lock()
        # Held while a query is handed to Zenoh, and by close(): Zenoh's querier may not be
        # undeclared while another thread is inside its get() (a matching listener's send,
        # whose reply woke the asker that now closes).
        self._using = threading.Lock()
        self._closed = False
        self._listener = self.querier.declare_matching_listener(self._on_matching)

    def available(self) -> bool:
        """Something serves the key now (a queryable matches it)."""
        with self._using:
            if self._closed:
                return False
            # a MatchingStatus at run time, though zenoh's stub says bool
            return bool(self.querier.matching_status.matching)  # type: ignore[attr-defined]

    def ask_then(self, request: Any, timeout_s: float, done: Callable[[R | Error], None]) -> None:
        """Ask without waiting: ``done(reply or Error)`` runs once, on a thread of Zenoh's or of the
        deadlines', within ``timeout_s`` (plus the time ``done`` of an earlier ask takes)."""
        ask: _Ask[R] = _Ask(self, done, time.monotonic() + timeout_s)
        payload = encode(request)
        DEADLINES.at(ask.deadline, ask.expire)
        with self._lock:
            if not self.available():
                # sent when a queryable appears, if in time (the ones whose time ran out go)
                self._waiting = [(a, p) for a, p in self._waiting if not a.over]
                self._waiting.append((ask, payload))
                return
        self._send(ask, payload)

    def ask(self, request: Any, timeout_s: float) -> R | Error:
        """Ask and wait for the answer (from a worker thread or a client, never a main loop)."""
        box: list[R | Error] = []
        answered = threading.Event()

        def done(result: R | Error) -> None:
            box.append(result)
            answered.set()

        self.ask_then(request, timeout_s, done)
        answered.wait()
        return box[0]

    def _send(self, ask: _Ask[R], payload: bytes) -> None:
        with ask.lock:
            if ask.over:
                return
            ask.sent = True
        with self._using:
            if self._closed:
                ask.resolve(self.error("unavailable", "the asker was closed before the query was sent"))
                return
            try:
                self.querier.get(
                    zenoh.handlers.Callback(ask.on_reply, ask.on_end),
                    payload=payload,
                    encoding=self.encoding,
                    attachment=ATTACHMENT,
                    cancellation_token=ask.cancel,
                )
            except Exception as exc:  # a closed session while stopping, mostly
                ask.resolve(self.error("unavailable", f"the query could not be sent: {exc}"))

    def _on_matching(self, status: zenoh.MatchingStatus) -> None:
        if not status.matching:
            return
        with self._lock:
            waiting, self._waiting = self._waiting, []
        for ask, payload in waiting:
            self._send(ask, payload)

    # -- what an answer becomes ---------------------------------------------------------
    def read(self, reply: zenoh.Reply) -> R | Error:
        if reply.ok is not None:
            theirs = version_of(getattr(reply.ok, "attachment", None))
            try:
                answer = decode(reply.ok.payload.to_bytes(), self.reply_type)
            except DecodeError as exc:
                return Error(code="bad_reply", where=self.key,
                             detail=f"the reply does not decode: {exc}{between(theirs, 'the answering peer')}")  # fmt: skip
            return _versioned(answer, theirs)
        body = reply.err.payload.to_bytes() if reply.err is not None else b""
        try:
            return decode(body, Error)  # an error reply carries no version: said as it came
        except DecodeError:
            text = body[:300].decode("utf-8", "replace")
            return Error(code="error_reply", detail=f"an error reply that is not an Error: {text!r}", where=self.key)

    def error(self, code: Any, detail: str) -> Error:
        return Error(code=code, detail=detail, where=self.key)

    def waited(self, ask: _Ask[R]) -> str:
        return f"{time.monotonic() - ask.started:.1f} s"

    def close(self) -> None:
        with self._using:
            self._closed = True
            self._listener.undeclare()
            self.querier.undeclare()


class Answerer:
    """One queryable's decoding and replies: the only place a query's payload is read."""

    def __init__(self, key: str, topic: Topic) -> None:
        if topic.kind != "queryable":
            raise ValueError(f"{topic.name} is a {topic.kind}, not a queryable: nothing to answer")
        self.key, self.topic = key, topic
        self.reply_encoding = encoding(topic.reply_schema)
        self.error_encoding = encoding("opportune.Error")

    def request(self, query: zenoh.Query) -> Any:
        """The query's request decoded as the topic's type; :class:`DecodeError` if it is not one
        (naming both versions when the asker is of another release)."""
        payload = query.payload
        try:
            return decode(payload.to_bytes() if payload is not None else b"", self.topic.message)
        except DecodeError as exc:
            raise versioned_error(exc, getattr(query, "attachment", None), "the asking peer") from None

    def reply(self, query: zenoh.Query, value: Any) -> None:
        query.reply(self.key if "*" not in self.key else query.key_expr, encode(value),
                    encoding=self.reply_encoding, attachment=ATTACHMENT)  # fmt: skip

    def reply_error(self, query: zenoh.Query, error: Error) -> None:
        # zenoh-python's reply_err takes no attachment (a TypeError at run time): an error reply
        # goes unversioned, which an older asker reads as before
        query.reply_err(encode(error), encoding=self.error_encoding)


def versioned_error(exc: DecodeError, attached: Any, who: str) -> DecodeError:
    """``exc``, its detail naming both versions when the sender is of another release."""
    said = between(version_of(attached), who)
    if not said or exc.error.code != "invalid_field":
        return exc
    return DecodeError(msgspec.structs.replace(exc.error, detail=(exc.error.detail + said)[:2000]))


# The codes an older or newer peer answers when it cannot read what this one sent
_UNREAD = frozenset({"invalid_field", "malformed_json"})


# The fields 0.3.0 added to a submit (a 0.2.0 user layer refuses them as unknown)
SUBMIT_FIELDS = ("request_id", "client", "client_request_id")


def older_peer_refused(reply: Any, fields: tuple[str, ...]) -> bool:
    """``reply`` is a peer of 0.2.0 or earlier refusing one of ``fields``, new to it (so what
    was sent made nothing there, and may be sent again without them)."""
    errors = getattr(reply, "errors", None)
    if not isinstance(errors, list):
        return False
    places = tuple(f"$.{f}" for f in fields)
    return any(isinstance(e, Error) and e.code == "invalid_field" and e.where.startswith(places)
               and f"Opportune {EARLIER}" in e.detail for e in errors)  # fmt: skip


def _versioned(answer: Any, theirs: str) -> Any:
    """An answer from a peer of another release that refused what it was sent: its errors
    name both versions (an ``Error``, or a ``Rejected`` whose errors say a field it does not know)."""
    said = between(theirs, "the answering peer")
    if not said:
        return answer
    if isinstance(answer, Error):
        return msgspec.structs.replace(answer, detail=(answer.detail + said)[:2000]) if answer.code in _UNREAD else answer
    errors = getattr(answer, "errors", None)
    if isinstance(errors, list) and any(isinstance(e, Error) and e.code in _UNREAD for e in errors):
        fixed = [msgspec.structs.replace(e, detail=(e.detail + said)[:2000]) if e.code in _UNREAD else e for e in errors]
        return msgspec.structs.replace(answer, errors=fixed)
    return answer


def size_of(payload: zenoh.ZBytes | None) -> int:
    return len(payload.to_bytes()) if payload is not None else 0
