"""Writing a layer: what it hears from above, what it sends below, what it reports up.

A layer is one peer process.  It is built on :mod:`opportune.components.runtime.peer`
(one queue, one main thread; Zenoh callbacks only enqueue; the liveliness
token ``alive/<name>`` declared last, once every subscriber and queryable
is up) and adds the vocabulary of a hierarchy:

- **roles**: each key expression a layer serves has a role (``above``: what
  it receives from the level above, ``below``: what it sends down,
  ``up``: its generalized state, ``below_state``: the states of the level
  below, ``below_alive``: that level's liveliness token, or any other name),
  and each role is a topic of the table (``schemas/topics.py``) with what
  the layer does on it (:mod:`.keys`: publish, subscribe, answer, ask,
  watch).  A deployment file may point any role elsewhere
  (``keys = { up = "data/nav/pose" }``), so a layer is attached by naming its
  keys, with no change to the others; the role's type goes with it.
- **inputs** (:meth:`Link.receive`, :meth:`Link.answer`): a subscriber or a
  queryable on a role.  The payload is decoded strictly as the topic's type;
  a bad one is logged, counted, published on the ``refused`` role when the
  layer has one (the error and the size, not the bytes) and (a query)
  answered with the error; the handler only ever sees a typed value.
- **outputs** (:meth:`Link.publish`): a typed value on a role's key, through
  a publisher declared once with the topic's encoding.
- **asking** (:meth:`Link.ask`): a query on a role, never waited for on the
  main loop: the answer (the reply, or one ``Error``: ``unavailable``,
  ``no_answer``, ``bad_reply``, ``error_reply``) comes back to it.
- **generalization** (:class:`Upward`): the layer turns what it gets from
  below into the state the level above reads (poses into "at location X",
  a robot's state into a task pool) and offers it upward; it goes out at
  once when it changed and every ``period_s`` otherwise, so a layer that
  attaches later hears it soon.
- **liveliness** (:meth:`Link.watch`): a handler told when the layer below
  appears or goes away, so a layer can hand work down only while someone
  takes it.
- **its own topics**: a role whose topic is not in the table (a
  :class:`~opportune.schemas.topics.Topic` of the layer's module) is brought
  by the layer: it answers ``schema/<schema name>`` with the topic and its
  JSON Schema, so a recorder that never imported the layer records it typed.

A minimal layer (docs/layers.md has a whole one)::

    ECHO = Topic("echo", "data/echo", "publication", "example.Echo", SubtaskCommand, "up",
                 ("layer",), ("recorder",), "the commands, echoed")

    class EchoConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
        ROLES = {"above": subscribes(topics.COMMAND), "up": publishes(ECHO)}

    class Echo(Layer):
        Config = EchoConfig

        def __init__(self, link: Link, config: EchoConfig) -> None:
            super().__init__(link, config)
            link.receive("above", self.on_command)

        def on_command(self, command: SubtaskCommand, sample: zenoh.Sample) -> None:
            self.link.publish("up", command)

    if __name__ == "__main__":
        sys.exit(run_layer(None, Echo, "echo"))

docs/layers.md says how to attach such a module to a deployment.
"""

from __future__ import annotations

import json
import logging
import time
import warnings
import weakref
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any, ClassVar, Generic, TypeVar, cast, overload

import msgspec
import zenoh

from opportune.components.errors import InputError
from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.components.runtime.wire import Answerer, Asker, Outlet, size_of, versioned_error
from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.common import Error
from opportune.schemas.keys import fill
from opportune.schemas.records import Refused, TopicSchema
from opportune.schemas.registry import TYPES, schema_of
from opportune.schemas.topics import SCHEMA_SERVICE, Topic

from .roles import WRITES, OldRole, Use, key_problems, layer_keys, use_of

log = logging.getLogger("opportune.layer")
T = TypeVar("T")
M = TypeVar("M")  # what a role's topic carries (a queryable: its request)
R = TypeVar("R")  # a queryable's reply
# A role: its name in ROLES, or (typed, so mypy checks the handler or value) its Use.
RoleOf = str | Use[Any, Any]


# each config class's ROLES as read (its mapping, its uses): a 0.1 role warns once, not at every config
_READ_ROLES: weakref.WeakKeyDictionary[type, tuple[Mapping[str, Any], dict[str, Use]]] = weakref.WeakKeyDictionary()


class LayerConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    """A layer's config: the peer's, plus the key expressions it serves by role."""

    # role -> key expression, overriding the default (relative to opportune/<robot>/)
    keys: dict[str, str] = {}
    # The roles this layer serves, each a topic and what it does there; a subclass sets it.
    # (A function of Keys, as in 0.1, is still read, warned: roles.use_of.)
    ROLES: ClassVar[Mapping[str, Use | OldRole]] = {}

    def __post_init__(self) -> None:
        super().__post_init__()  # the robot and the name, chunks of its keys
        problems = key_problems(self.keys, self.uses())
        if problems:  # msgspec reports it as a validation error of the config
            raise ValueError("; ".join(problems))

    @classmethod
    def uses(cls) -> dict[str, Use]:
        """``ROLES``, each as a :class:`Use` (read once a class, so a 0.1 role warns once)."""
        read = _READ_ROLES.get(cls)
        if read is None or read[0] is not cls.ROLES:
            read = _READ_ROLES[cls] = (cls.ROLES, {role: use_of(role, given) for role, given in cls.ROLES.items()})
        return read[1]

    def roles(self) -> dict[str, tuple[Use, str]]:
        """Every role this layer serves, with what it does there and its resolved key:
        what the layer declares, and what the access-control rules of a deployment allow."""
        uses = self.uses()
        keys = layer_keys(self.robot, self.keys, uses)
        return {role: (use, keys[role]) for role, use in uses.items()}


class Link:
    """A layer's connection to the levels around it, on one :class:`Runtime`."""

    def __init__(self, rt: Runtime, roles: Mapping[str, tuple[Use, str]]) -> None:
        self.rt = rt
        self.keys: dict[str, str] = {role: key for role, (_, key) in roles.items()}
        self.roles: dict[str, Use] = {role: use for role, (use, _) in roles.items()}
        self.entities: list[Any] = []  # kept so nothing is undeclared before the session closes
        self.outlets: dict[str, Outlet] = {}
        self.askers: dict[str, Asker[Any]] = {}
        self._handlers: dict[str, Callable[[Any], None]] = {}  # what the layer's own threads post, by kind
        self._schemas: dict[str, str] = {}  # a 0.1 role's schema name, told by upward()
        self._bring_topics()

    # -- keys and time ----------------------------------------------------------
    def name(self, role: RoleOf) -> str:
        """A role's name: as given, or the one role of ``ROLES`` whose use it is."""
        if isinstance(role, str):
            return role
        named = [name for name, use in self.roles.items() if use is role] or [
            name for name, use in self.roles.items() if use == role]  # fmt: skip
        if len(named) != 1:
            raise KeyError(f"{'no role' if not named else 'roles ' + ', '.join(named)} of this layer "
                           f"{'is' if not named else 'are'} {role.how} {role.topic.name}: name the role")  # fmt: skip
        return named[0]

    def key(self, role: RoleOf, *chunks: str) -> str:
        """The key expression of ``role``, its ``*`` filled with ``chunks``."""
        role = self.name(role)
        try:
            key = self.keys[role]
        except KeyError:
            raise KeyError(f"this layer serves no role {role!r} (it serves {', '.join(self.keys)})") from None
        return fill(key, chunks) if chunks else key

    def topic(self, role: RoleOf) -> Topic[Any, Any]:
        role = self.name(role)
        try:
            return self.roles[role].topic
        except KeyError:
            raise KeyError(f"this layer serves no role {role!r} (it serves {', '.join(self.roles)})") from None

    def now(self) -> float:
        """Mission time in seconds (0 before the mission clock starts)."""
        return self.rt.clock.now() if self.rt.clock is not None else 0.0

    # -- inputs -----------------------------------------------------------------
    def refused(self, key: str, error: Error, size: int, encoding: str = "") -> None:
        """An input refused: logged and counted, and published on ``refused`` if the layer has it."""
        self.rt.reject(f"an input on {key}", f"{error.where}: {error.detail} [{error.code}]")
        if "refused" in self.roles:
            self.publish("refused", Refused(key=key, peer=self.rt.config.name, error=error, size_bytes=size,
                                            encoding=encoding[:200]))  # fmt: skip

    @overload
    def receive(self, role: Use[M, Any], handler: Callable[[M, zenoh.Sample], None]) -> None: ...
    @overload
    def receive(self, role: str, handler: Callable[[Any, zenoh.Sample], None]) -> None: ...
    @overload
    def receive(self, role: str, handler: Any, old_handler: Callable[[Any, zenoh.Sample], None]) -> None: ...

    def receive(self, role: RoleOf, handler: Any, old_handler: Callable[[Any, zenoh.Sample], None] | None = None) -> None:
        """Subscribe to ``role``; ``handler(value, sample)`` gets each payload decoded as the role's type.

        (0.1's ``receive(role, Type, handler)`` still works, warned: the payload decoded as ``Type``.)"""
        role = self.name(role)
        if old_handler is not None:
            _deprecated("Link.receive(role, Type, handler)", "Link.receive(role, handler): the role's topic gives the type")
            kind, handler = handler, old_handler
            self._learn(role, kind)
        else:
            kind = self.topic(role).message

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                value = decode(sample.payload.to_bytes(), kind)
            except DecodeError as exc:
                exc = versioned_error(exc, getattr(sample, "attachment", None), "the publishing peer")
                self.refused(str(sample.key_expr), exc.error, size_of(sample.payload), str(sample.encoding))
                return
            handler(value, sample)

        self.entities.append(self.rt.session.declare_subscriber(self.key(role), self.rt.enqueue(on_sample)))

    @overload
    def answer(
        self,
        role: Use[M, R],
        handler: Callable[[M, zenoh.Query], R | None],
        *,
        refuse: Callable[[Error], R] | None = None,
        answered: Callable[[M, R], None] | None = None,
    ) -> None: ...
    @overload
    def answer(
        self,
        role: str,
        handler: Callable[[Any, zenoh.Query], Any],
        old_handler: Callable[[Any, zenoh.Query], Any] | None = None,
        *,
        refuse: Callable[[Error], Any] | None = None,
        answered: Callable[[Any, Any], None] | None = None,
    ) -> None: ...

    def answer(
        self,
        role: RoleOf,
        handler: Callable[[Any, zenoh.Query], Any],
        old_handler: Callable[[Any, zenoh.Query], Any] | None = None,
        *,
        refuse: Callable[[Error], Any] | None = None,
        answered: Callable[[Any, Any], None] | None = None,
    ) -> None:
        """A queryable on ``role``: ``handler(request, query)`` returns the reply, or None
        when the layer replies later itself (:meth:`reply`, after saving what it was told).

        A request that does not decode gets ``reply_err`` with the :class:`Error`, or,
        with ``refuse``, the ordinary reply ``refuse(error)`` (a service whose reply
        type says "rejected" answers in it).  A handler that raises gets the caller an
        ``internal_error``, never silence.  ``answered(request, reply)`` runs after each
        reply to a request that decoded (to publish both for a recorder).

        (0.1's ``answer(role, Type, handler)`` still works, warned: the request decoded as
        the role's topic says, which for a role of the table is that ``Type``.)"""
        role = self.name(role)
        if old_handler is not None:
            _deprecated("Link.answer(role, Type, handler)", "Link.answer(role, handler): the role's topic gives the type")
            handler = old_handler
        answerer = self._answerer(role)

        def on_query(query: zenoh.Query) -> None:
            try:
                request = answerer.request(query)
            except DecodeError as exc:
                self.refused(str(query.key_expr), exc.error, size_of(query.payload),
                             str(query.encoding) if query.encoding is not None else "")  # fmt: skip
                self._say(answerer, query, None if refuse is None else refuse(exc.error), exc.error)
                return
            try:
                reply = handler(request, query)
            except Exception as exc:
                log.exception("answering on %s failed", answerer.key)
                error = Error(code="internal_error", detail=str(exc)[:500], where=answerer.key)
                self._say(answerer, query, None if refuse is None else refuse(error), error)
                return
            if reply is None:
                return  # the layer keeps the query and replies itself
            answerer.reply(query, reply)
            if answered is not None:
                answered(request, reply)

        self.entities.append(self.rt.session.declare_queryable(answerer.key, self.rt.enqueue(on_query)))

    def _answerer(self, role: str) -> Answerer:
        return Answerer(self.key(role), self.topic(role))

    @staticmethod
    def _say(answerer: Answerer, query: zenoh.Query, reply: msgspec.Struct | None, error: Error) -> None:
        if reply is None:
            answerer.reply_error(query, error)
        else:
            answerer.reply(query, reply)

    @overload
    def reply(self, role: Use[Any, R], query: zenoh.Query, value: R) -> None: ...
    @overload
    def reply(self, role: str, query: zenoh.Query, value: msgspec.Struct) -> None: ...

    def reply(self, role: RoleOf, query: zenoh.Query, value: Any) -> None:
        """Reply to a query of ``role`` kept earlier (its handler returned None), from any thread."""
        self._answerer(self.name(role)).reply(query, value)

    def reply_error(self, role: RoleOf, query: zenoh.Query, error: Error) -> None:
        self._answerer(self.name(role)).reply_error(query, error)

    def watch(self, role: RoleOf, handler: Callable[[bool, str], None]) -> None:
        """Follow the liveliness tokens on ``role``: ``handler(present, key)`` when one appears or goes.

        Tokens already up when the layer starts are reported too (history)."""
        role = self.name(role)

        def on_token(sample: zenoh.Sample) -> None:
            handler(sample.kind == zenoh.SampleKind.PUT, str(sample.key_expr))

        self.entities.append(
            self.rt.session.liveliness().declare_subscriber(self.key(role), self.rt.enqueue(on_token), history=True)
        )
        self.rt.reads.append(self.key(role))

    # -- asking -----------------------------------------------------------------
    def asker(self, role: RoleOf) -> Asker[Any]:
        role = self.name(role)
        asker = self.askers.get(role)
        if asker is None:
            asker = self.askers[role] = Asker(self.rt.session, self.key(role), self.topic(role))
        return asker

    @overload
    def ask(self, role: Use[M, R], request: M, timeout_s: float, then: Callable[[R | Error], None]) -> None: ...
    @overload
    def ask(self, role: str, request: msgspec.Struct, timeout_s: float, then: Callable[[Any], None]) -> None: ...

    def ask(self, role: RoleOf, request: Any, timeout_s: float, then: Callable[[Any], None]) -> None:
        """Ask ``role``; ``then(reply or Error)`` runs on the main loop when the answer comes.

        The main loop goes on meanwhile: no layer waits on another layer."""
        self.asker(role).ask_then(request, timeout_s, lambda result: self.rt.queue.put((then, result)))

    @overload
    def ask_now(self, role: Use[M, R], request: M, timeout_s: float) -> R | Error: ...
    @overload
    def ask_now(self, role: str, request: msgspec.Struct, timeout_s: float) -> Any: ...

    def ask_now(self, role: RoleOf, request: Any, timeout_s: float) -> Any:
        """Ask ``role`` and wait: for a layer's own worker thread, never its main loop."""
        return self.asker(role).ask(request, timeout_s)

    # -- the main loop -------------------------------------------------------------
    def inbox(self, handler: Callable[[T], None]) -> Inbox[T]:
        """Where the layer's own threads hand the main loop items for ``handler`` (a worker's
        result): ``placed = link.inbox(self.on_placed)``, then ``placed.post(outcome)`` from any
        thread.  Typed by the handler, so mypy checks each item posted; no kind's name."""
        return Inbox(self.rt, handler)

    def on(self, kind: str, handler: Callable[[Any], None]) -> None:
        """Handle items that the layer's own threads :meth:`post` under ``kind`` (deprecated: :meth:`inbox`)."""
        _deprecated("Link.on(kind, handler)", "Link.inbox(handler), and post on the Inbox it gives")
        self._handlers[kind] = handler

    def post(self, kind: str, item: Any) -> None:
        """Hand ``item`` to the main loop, to the handler :meth:`on` gave ``kind`` (deprecated: :meth:`inbox`)."""
        _deprecated("Link.post(kind, item)", "Inbox.post(item) on the Inbox that Link.inbox(handler) gives")
        self.rt.queue.put((lambda posted: self.dispatch(kind, posted), item))

    def pending(self) -> bool:
        """More items are waiting on the main loop (a layer may batch its replies)."""
        return not self.rt.queue.empty()

    def dispatch(self, kind: str, item: Any) -> None:
        handler = self._handlers.get(kind)
        if handler is None:
            log.error("nothing handles %s", kind)
            return
        handler(item)

    # -- outputs ----------------------------------------------------------------
    @overload
    def publish(self, role: Use[M, Any], value: M, *chunks: str) -> None: ...
    @overload
    def publish(self, role: str, value: msgspec.Struct, *chunks: str) -> None: ...

    def publish(self, role: RoleOf, value: Any, *chunks: str) -> None:
        """Publish ``value`` on ``role`` (its ``*`` filled with ``chunks``), its schema in the encoding.

        (0.1's ``publish(role, value, schema, *chunks)`` still works, warned: one chunk more
        than the key has ``*`` is the schema name, which only a layer's own role needs.)"""
        role = self.name(role)
        if len(chunks) == self.key(role).split("/").count("*") + 1:
            _deprecated("Link.publish(role, value, schema, *chunks)",
                        "Link.publish(role, value, *chunks): the role's topic names the schema")  # fmt: skip
            self._learn(role, type(value), chunks[0], writes=True)
            chunks = chunks[1:]
        elif self.topic(role).message is None:
            self._learn(role, type(value), writes=True)
        outlet = self.outlets.get(role)
        if outlet is None:
            outlet = self.outlets[role] = Outlet(self.rt.session, self.key(role), self.topic(role))
        outlet.put(value, *chunks)

    @overload
    def upward(self, role: Use[M, Any], period_s: float) -> Upward[M]: ...
    @overload
    def upward(self, role: str, period_s: float) -> Upward[Any]: ...
    @overload
    def upward(self, role: str, schema: str, /, period_s: float) -> Upward[Any]: ...

    def upward(self, role: RoleOf, *given: str | float, period_s: float | None = None) -> Upward[Any]:
        """The generalized state going up on ``role``, at once when changed and every ``period_s``.

        (0.1's ``upward(role, schema, period_s)`` still works, warned.)"""
        role = self.name(role)
        if given and isinstance(given[0], str):
            _deprecated("Link.upward(role, schema, period_s)", "Link.upward(role, period_s): the role's topic names the schema")
            self._schemas[role] = given[0]
            given = given[1:]
        if given and period_s is None and isinstance(given[0], int | float):
            period_s, given = float(given[0]), given[1:]
        if period_s is None or given:
            raise TypeError("Link.upward(role, period_s) takes a role and a period in seconds")
        return Upward(self, role, period_s)

    def _learn(self, role: str, message: Any, schema: str = "", writes: bool = False) -> None:
        """A 0.1 role of the layer's own: its type is known once the layer uses it, and then
        the topic is brought (its schema answered) like any of a layer's own topics."""
        use = self.roles.get(role)
        if use is None or use.how != "legacy" or use.topic.message is not None:
            return
        name = schema or self._schemas.get(role) or f"{getattr(message, '__module__', 'layer')}.{message.__name__}"
        self.roles[role] = replace(use, topic=replace(use.topic, message=message, schema=name))
        if writes:  # what it publishes, it answers the schema of
            self._bring({role: replace(self.roles[role], how="publish", old=None)})

    # -- the topics a layer brings ------------------------------------------------------
    def _bring_topics(self) -> None:
        """Answer ``schema/<name>`` for each role whose topic the table does not hold, so a
        recorder (of this deployment, or attached later) can record it with its JSON Schema."""
        self._bring({role: use for role, use in self.roles.items() if use.topic.message is not None})

    def _bring(self, roles: Mapping[str, Use]) -> None:
        brought: dict[str, TopicSchema] = {}
        for role, use in roles.items():
            topic = use.topic
            if topic.schema in TYPES or topic.kind == "liveliness" or use.how not in WRITES:
                continue
            brought[topic.schema] = TopicSchema(
                schema=topic.schema,
                key=self.keys[role],
                kind="queryable" if topic.kind == "queryable" else "publication",
                json_schema=json.dumps(schema_of(topic.message, topic.schema)),
                reply_schema=topic.reply_schema or None,
                reply_json_schema=json.dumps(schema_of(topic.reply, topic.reply_schema)) if topic.reply else None,
            )
        for name, schema in brought.items():
            answerer = Answerer(self.rt.keys.schema(name), SCHEMA_SERVICE)

            def on_query(query: zenoh.Query, answerer: Answerer = answerer, schema: TopicSchema = schema) -> None:
                if query.payload is not None:  # an empty query asks as well as a GetSchema
                    try:
                        answerer.request(query)
                    except DecodeError as exc:
                        answerer.reply_error(query, exc.error)
                        return
                answerer.reply(query, schema)

            self.entities.append(self.rt.session.declare_queryable(answerer.key, self.rt.enqueue(on_query)))
            log.info("brings topic %s on %s (its schema on %s)", name, schema.key, answerer.key)

    def close(self) -> None:
        for outlet in self.outlets.values():
            outlet.close()
        for asker in self.askers.values():
            asker.close()


def _deprecated(old: str, new: str) -> None:
    warnings.warn(f"{old} is deprecated since 0.3.0 and goes in 0.4.0: use {new} (docs/layers.md)",
                  DeprecationWarning, stacklevel=3)  # fmt: skip


class Inbox(Generic[T]):
    """Items of one type that a layer's own threads hand its main loop, each to one handler
    (:meth:`Link.inbox`).  ``post`` may be called from any thread; the handler runs on the
    main loop, as every input does."""

    def __init__(self, rt: Runtime, handler: Callable[[T], None]) -> None:
        self._rt = rt
        self._handler = handler

    def post(self, item: T) -> None:
        self._rt.queue.put((self._handler, item))


class Upward(Generic[M]):
    """A layer's generalized state, going up on one role.

    :meth:`offer` it after every change of what the layer knows: it is
    published at once when ``changed`` (the layer says what counts as a
    change: a location reached, not a progress that creeps on), else only
    when ``period_s`` of real time has passed, so the level above hears of a
    change at once and a late joiner within a period."""

    def __init__(self, link: Link, role: str, period_s: float) -> None:
        self.link, self.role, self.period_s = link, role, period_s
        self.last: M | None = None
        self.next_periodic = 0.0
        self.sent = 0

    def due(self) -> bool:
        """A periodic offer would go out now (so a costly state is built only then)."""
        return self.last is None or time.monotonic() >= self.next_periodic

    def offer(self, state: M, changed: bool = False) -> bool:
        wall = time.monotonic()
        if not (changed or self.last is None or wall >= self.next_periodic):
            return False
        self.next_periodic = wall + self.period_s
        self.last = state
        self.sent += 1
        self.link.publish(self.role, cast(Any, state))  # the role named, the type checked at upward()
        return True


class Layer:
    """The base of a layer: subclass it, set ``Config``, declare inputs in ``__init__``.

    ``__init__`` runs before the liveliness token is declared, so a layer is
    ready (to the launcher, to the layer above) only once its inputs are up.
    ``start(now)`` runs once the mission clock has started, before any input
    is handled (to open what is named by the mission, such as a journal);
    ``tick(now)`` then runs on the main loop at a steady rate; ``close()``
    before the session closes."""

    Config: ClassVar[type[LayerConfig]] = LayerConfig

    def __init__(self, link: Link, config: Any) -> None:
        self.link = link
        self.config = config

    def start(self, now: float) -> None:
        pass

    def tick(self, now: float) -> None:
        pass

    def close(self) -> None:
        pass


L = TypeVar("L", bound=Layer)


class _Host:
    """What :func:`serve` runs: the queue's items to the layer's handlers, ticks to ``tick``."""

    def __init__(self, link: Link, layer: Layer) -> None:
        self.link, self.layer = link, layer
        self.started = False

    def _start(self) -> None:
        # serve() starts the clock before its loop, so this runs before any input
        self.started = True
        self.layer.start(self.link.now())

    def handle(self, handler: Callable[[Any], None], item: Any) -> None:
        if not self.started:
            self._start()
        handler(item)

    def tick(self) -> None:
        if self.link.rt.clock is None:
            return
        if not self.started:
            self._start()
        self.layer.tick(self.link.now())

    def close(self) -> None:
        self.layer.close()
        self.link.close()


def build_layer(rt: Runtime, config: LayerConfig, layer: type[L]) -> tuple[Link, L]:
    """Make a layer on a runtime (what :func:`run_layer` does before the token)."""
    link = Link(rt, config.roles())
    try:
        return link, layer(link, config)
    except ValueError as exc:  # a setting the config's types cannot check (a start location not on the map)
        raise InputError(Error(code="invalid_config", detail=str(exc), where=config.name)) from None


def run_layer(argv: list[str] | None, layer: type[Layer], prog: str, tick_s: float = 0.05) -> int:
    """Run ``layer`` as a peer process: ``python -m your.module --config JSON``."""

    def build(rt: Runtime, config: LayerConfig) -> _Host:
        return _Host(*build_layer(rt, config, layer))

    return serve(argv, layer.Config, prog, build, tick_s=tick_s)
