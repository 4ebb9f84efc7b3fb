"""A layer without processes or a network: a mock link for unit tests of a peer's glue.

A layer's core is tested on its own; what it does around the core (decode,
save, publish, reply, in that order) is its *glue*, and that is what this
module lets a unit test drive, on the real :class:`~.api.Link` and the real
layer class, with a :class:`FakeSession` in place of Zenoh's::

    with MockLayer(TaskPeer, {"robot": "r", "name": "task", "journal": str(path)}) as layer:
        query = layer.query("above", AddTask(task=TASK))   # a query arrives on srv/tasks
        layer.run()                                        # the main loop handles what is queued
        assert layer.replies(query) == [Accepted(task_id="t1")]
        assert layer.published("up")[-1].tasks[0].task.id == "t1"

Everything the layer sends is kept, in order, in :attr:`FakeSession.log`
(``("put", key, value)``, ``("reply", key, value)``, ``("ask", key, request)``),
so a test can check what came before what.  Asks are answered by the test
(:meth:`MockLayer.answer`) or left unanswered (:meth:`MockLayer.expire`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import msgspec

from opportune.components.runtime.config import PeerConfig, decode_config
from opportune.components.runtime.peer import Runtime
from opportune.components.runtime.signals import StopFlag
from opportune.schemas.codec import decode, encode
from opportune.schemas.version import ATTACHMENT

from .api import Layer, Link, _Host, build_layer

L = TypeVar("L", bound=Layer)


class _Payload:
    def __init__(self, data: bytes) -> None:
        self.data = data

    def to_bytes(self) -> bytes:
        return self.data

    def __len__(self) -> int:
        return len(self.data)


class FakeSample:
    def __init__(self, key: str, data: bytes, encoding: str = "application/json",
                 attachment: bytes | None = ATTACHMENT) -> None:  # fmt: skip
        self.key_expr, self.payload, self.encoding = key, _Payload(data), encoding
        self.attachment = _Payload(attachment) if attachment is not None else None  # the sender's version
        self.kind: Any = None  # a zenoh.SampleKind where a test sets one (a token's PUT or DELETE)
        self.timestamp = None


class FakeQuery:
    """A query as a queryable gets it; its replies are kept on it and in the session's log."""

    def __init__(self, session: FakeSession, key: str, data: bytes | None, attachment: bytes | None = ATTACHMENT) -> None:
        self.session, self.key_expr = session, key
        self.payload = _Payload(data) if data is not None else None
        self.attachment = _Payload(attachment) if attachment is not None else None  # the asker's version
        self.encoding = "application/json"
        self.replies: list[tuple[str, bytes]] = []  # ("ok" or "err", payload)

    def reply(self, key: Any, payload: bytes, encoding: Any = None, attachment: Any = None) -> None:
        if self.session.before_reply is not None:
            self.session.before_reply()
        self.replies.append(("ok", payload))
        self.session.log.append(("reply", str(key), payload))

    def reply_err(self, payload: bytes, encoding: Any = None, attachment: Any = None) -> None:
        self.replies.append(("err", payload))
        self.session.log.append(("reply_err", self.key_expr, payload))


class _Entity:
    def __init__(self, session: FakeSession, key: str, callback: Callable[[Any], None] | None = None) -> None:
        self.session, self.key, self.callback = session, key, callback

    def undeclare(self) -> None:
        self.session.undeclared.append(self.key)


class _Publisher(_Entity):
    def put(self, payload: bytes, attachment: Any = None) -> None:
        self.session.log.append(("put", self.key, payload))


@dataclass
class _Asked:
    key: str
    payload: bytes
    on_reply: Callable[[Any], None]
    on_end: Callable[[], None]


class _Status:
    def __init__(self, matching: bool) -> None:
        self.matching = matching


class _Querier(_Entity):
    def __init__(self, session: FakeSession, key: str) -> None:
        super().__init__(session, key)

    @property
    def matching_status(self) -> _Status:
        return _Status(self.key not in self.session.unserved)

    def declare_matching_listener(self, callback: Callable[[Any], None]) -> _Entity:
        return _Entity(self.session, self.key, callback)

    def get(self, handler: Any, *, payload: bytes, encoding: Any = None, attachment: Any = None,
            cancellation_token: Any = None) -> None:  # fmt: skip
        self.session.log.append(("ask", self.key, payload))
        self.session.asked.append(_Asked(self.key, payload, handler.callback, handler.drop))


class _Liveliness:
    def __init__(self, session: FakeSession) -> None:
        self.session = session

    def declare_subscriber(self, key: str, callback: Callable[[Any], None], history: bool = False) -> _Entity:
        entity = _Entity(self.session, key, callback)
        self.session.watchers.append(entity)
        return entity

    def declare_token(self, key: str) -> _Entity:
        return _Entity(self.session, key)


@dataclass
class FakeSession:
    """What a :class:`~.api.Link` needs of a Zenoh session, keeping everything it is told."""

    log: list[tuple[str, str, bytes]] = field(default_factory=list)
    subscribers: dict[str, _Entity] = field(default_factory=dict)
    queryables: dict[str, _Entity] = field(default_factory=dict)
    watchers: list[_Entity] = field(default_factory=list)
    asked: list[_Asked] = field(default_factory=list)
    unserved: set[str] = field(default_factory=set)  # keys nothing answers (an ask waits, then: unavailable)
    undeclared: list[str] = field(default_factory=list)
    before_reply: Callable[[], None] | None = None  # a test's look at the world just before a reply goes

    def declare_subscriber(self, key: str, callback: Callable[[Any], None]) -> _Entity:
        self.subscribers[key] = _Entity(self, key, callback)
        return self.subscribers[key]

    def declare_queryable(self, key: str, callback: Callable[[Any], None]) -> _Entity:
        self.queryables[key] = _Entity(self, key, callback)
        return self.queryables[key]

    def declare_publisher(self, key: str, encoding: Any = None) -> _Publisher:
        return _Publisher(self, key)

    def declare_querier(self, key: str, **_: Any) -> _Querier:
        return _Querier(self, key)

    def liveliness(self) -> _Liveliness:
        return _Liveliness(self)


class MockLayer(Generic[L]):
    """A layer class built on a :class:`FakeSession`, driven by the test."""

    def __init__(self, layer: type[L], config: dict[str, Any], *, now_s: float = 0.0) -> None:
        self.session = FakeSession()
        self.config: PeerConfig = decode_config(msgspec.json.encode(config), layer.Config)
        self.rt = Runtime(self.config, self.session, StopFlag())  # type: ignore[arg-type]
        self.now_s = now_s
        self.rt.clock = _Fixed(self)  # type: ignore[assignment]
        link, built = build_layer(self.rt, self.config, layer)
        self.link: Link = link
        self.layer: L = built  # the layer's own class: a test reads its state typed
        self.host = _Host(link, built)

    def __enter__(self) -> MockLayer[L]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.host.close()

    # -- inputs ----------------------------------------------------------------------
    def query(self, role: str, request: Any, raw: bytes | None = None) -> FakeQuery:
        """A query on ``role`` (its request, or ``raw`` bytes), queued for the main loop."""
        return self.query_key(self.link.key(role), request, raw)

    def query_key(self, key: str, request: Any, raw: bytes | None = None) -> FakeQuery:
        """A query on a queryable the layer declared on ``key`` (None: an empty query)."""
        data = raw if raw is not None else None if request is None else encode(request)
        query = FakeQuery(self.session, key, data)
        self.session.queryables[key].callback(query)  # type: ignore[misc]
        return query

    def sample(self, role: str, value: Any = None, raw: bytes | None = None) -> None:
        key = self.link.key(role).replace("*", "x")
        sample = FakeSample(key, raw if raw is not None else encode(value))
        self.session.subscribers[self.link.key(role)].callback(sample)  # type: ignore[misc]

    def answer(self, asked: _Asked, reply: Any, *, error: bool = False) -> None:
        """Answer an ask of the layer's, as the peer it asked would."""
        payload = encode(reply)
        ok = None if error else FakeSample(asked.key, payload)
        err = FakeSample(asked.key, payload) if error else None
        asked.on_reply(type("Reply", (), {"ok": ok, "err": err})())
        asked.on_end()

    def expire(self, asked: _Asked) -> None:
        """The ask's query ends with no reply (its time ran out)."""
        asked.on_end()

    # -- the main loop -------------------------------------------------------------------
    def run(self, ticks: int = 1) -> None:
        """Handle everything queued, then tick ``ticks`` times (each handling what the tick queued)."""
        for _ in range(ticks):
            while not self.rt.queue.empty():
                handler, item = self.rt.queue.get_nowait()
                self.host.handle(handler, item)
            self.host.tick()
        while not self.rt.queue.empty():
            handler, item = self.rt.queue.get_nowait()
            self.host.handle(handler, item)

    # -- what it said -------------------------------------------------------------------
    def published(self, role: str) -> list[Any]:
        """What the layer published on ``role``, decoded as the role's type, in order."""
        key, kind = self.link.key(role), self.link.topic(role).message
        prefix = key.split("*", 1)[0]
        return [decode(p, kind) for what, k, p in self.session.log if what == "put" and
                (k == key or ("*" in key and k.startswith(prefix)))]  # fmt: skip

    def replies(self, query: FakeQuery, role: str = "above") -> list[Any]:
        kind = self.link.topic(role).reply
        from opportune.schemas.common import Error

        return [decode(p, kind if how == "ok" else Error) for how, p in query.replies]


class _Fixed:
    """A mission clock the test sets (``MockLayer.now_s``)."""

    def __init__(self, mock: MockLayer) -> None:
        self.mock, self.epoch, self.speed = mock, 0.0, 1.0

    def now(self, wall: float | None = None) -> float:
        return self.mock.now_s

    def now_s(self) -> int:
        return int(self.mock.now_s)
