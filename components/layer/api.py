"""Writing a layer: what it hears from above, what it sends below, what it reports up.

A layer is one peer process.  It is built on :mod:`opportune.components.runtime.peer`
(one queue, one main thread; Zenoh callbacks only enqueue; the liveliness
token ``alive/<name>`` declared last, once every subscriber and queryable
is up) and adds the vocabulary of a hierarchy:

- **roles**: each key expression a layer serves has a role (``above``: what
  it receives from the level above, ``below``: what it sends down,
  ``up``: its generalized state, ``below_state``: the states of the level
  below, ``below_alive``: that level's liveliness token, or any other name).
  The layer's config class lists them with their defaults; a deployment
  file may point any of them elsewhere (``keys = { up = "data/nav/pose" }``),
  so a layer is attached by naming its keys, with no change to the others.
- **inputs** (:meth:`Link.receive`, :meth:`Link.answer`): a subscriber or a
  queryable on a role.  The payload is decoded strictly on the main loop;
  a bad one is logged, counted and (a query) answered with the error, and
  the handler only ever sees a typed value.
- **outputs** (:meth:`Link.publish`): a typed value on a role's key.
- **generalization** (:class:`Upward`): the layer turns what it gets from
  below into the state the level above reads (poses into "at location X",
  a robot's state into a task pool) and offers it upward; it goes out at
  once when it changed and every ``period_s`` otherwise, so a layer that
  attaches later hears it soon.
- **liveliness** (:meth:`Link.watch`): a handler told when the layer below
  appears or goes away, so a layer can hand work down only while someone
  takes it.

A minimal layer::

    class EchoConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
        ROLES = {"above": Keys.subtask_command, "up": lambda k: f"{k.base}/data/echo"}

    class Echo(Layer):
        Config = EchoConfig

        def __init__(self, link: Link, config: EchoConfig) -> None:
            super().__init__(link, config)
            link.receive("above", SubtaskCommand, self.on_command)

        def on_command(self, command: SubtaskCommand, sample: zenoh.Sample) -> None:
            self.link.publish("up", command, "opportune.SubtaskCommand")

    if __name__ == "__main__":
        sys.exit(run_layer(None, Echo, "echo"))

docs/layers.md says how to attach such a module to a deployment.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, TypeVar

import msgspec
import zenoh

from opportune.components.errors import InputError
from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error

from .keys import Default, fill, key_problems, layer_keys

log = logging.getLogger("opportune.layer")
T = TypeVar("T")
JSON = "application/json"


class LayerConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    """A layer's config: the peer's, plus the key expressions it serves by role."""

    # role -> key expression, overriding the default (relative to opportune/<robot>/)
    keys: dict[str, str] = {}
    # The roles this layer serves and their defaults; a subclass sets it.
    ROLES: ClassVar[Mapping[str, Default]] = {}

    def __post_init__(self) -> None:
        problems = key_problems(self.keys, self.ROLES)
        if problems:  # msgspec reports it as a validation error of the config
            raise ValueError("; ".join(problems))


class Link:
    """A layer's connection to the levels around it, on one :class:`Runtime`."""

    def __init__(self, rt: Runtime, keys: Mapping[str, str]) -> None:
        self.rt = rt
        self.keys = dict(keys)
        self.entities: list[Any] = []  # kept so nothing is undeclared before the session closes
        self._handlers: dict[str, Callable[[Any], None]] = {}

    # -- keys and time ----------------------------------------------------------
    def key(self, role: str, *chunks: str) -> str:
        """The key expression of ``role``, its ``*`` filled with ``chunks``."""
        try:
            key = self.keys[role]
        except KeyError:
            raise KeyError(f"this layer serves no role {role!r} (it serves {', '.join(self.keys)})") from None
        return fill(key, chunks) if chunks else key

    def now(self) -> float:
        """Mission time in seconds (0 before the mission clock starts)."""
        return self.rt.clock.now() if self.rt.clock is not None else 0.0

    # -- inputs -----------------------------------------------------------------
    def receive(self, role: str, kind: Any, handler: Callable[[Any, zenoh.Sample], None]) -> None:
        """Subscribe to ``role``; ``handler(value, sample)`` gets each payload decoded as ``kind``."""
        tag = f"receive:{role}"

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                value = decode(sample.payload.to_bytes(), kind)
            except DecodeError as exc:
                self.rt.reject(f"a bad {role} on {sample.key_expr}", exc)
                return
            handler(value, sample)

        self._handlers[tag] = on_sample
        self.entities.append(self.rt.session.declare_subscriber(self.key(role), self.rt.enqueue(tag)))

    def answer(
        self,
        role: str,
        kind: Any,
        handler: Callable[[Any, zenoh.Query], msgspec.Struct | None],
        *,
        refuse: Callable[[Error], msgspec.Struct] | None = None,
        answered: Callable[[zenoh.Query, msgspec.Struct], None] | None = None,
    ) -> None:
        """A queryable on ``role``: ``handler(request, query)`` returns the reply,
        or None when the layer replies later itself (after saving what it was told).

        A request that does not decode gets ``reply_err`` with the :class:`Error`,
        or, with ``refuse``, the ordinary reply ``refuse(error)`` (a service whose
        reply type says "rejected" answers in it).  A handler that raises gets the
        caller an ``internal_error``, never silence.  ``answered(query, reply)``
        runs after each ordinary reply (to publish it for a recorder)."""
        tag = f"answer:{role}"

        def on_query(query: zenoh.Query) -> None:
            payload = query.payload
            key = self.key(role)
            try:
                request = decode(payload.to_bytes() if payload is not None else b"", kind)
            except DecodeError as exc:
                self.rt.reject(f"a bad request on {query.key_expr}", exc)
                if refuse is None:
                    query.reply_err(encode(exc.error), encoding=JSON)
                    return
                reply = refuse(exc.error)
            else:
                try:
                    reply = handler(request, query)
                except Exception as exc:
                    log.exception("answering on %s failed", key)
                    error = Error(code="internal_error", detail=str(exc), where=key)
                    if refuse is None:
                        query.reply_err(encode(error), encoding=JSON)
                        return
                    reply = refuse(error)
            if reply is None:
                return  # the layer keeps the query and replies itself
            query.reply(key, encode(reply), encoding=JSON)
            if answered is not None:
                answered(query, reply)

        self._handlers[tag] = on_query
        self.entities.append(self.rt.session.declare_queryable(self.key(role), self.rt.enqueue(tag)))

    def watch(self, role: str, handler: Callable[[bool, str], None]) -> None:
        """Follow the liveliness tokens on ``role``: ``handler(present, key)`` when one appears or goes.

        Tokens already up when the layer starts are reported too (history)."""
        tag = f"watch:{role}"

        def on_token(sample: zenoh.Sample) -> None:
            handler(sample.kind == zenoh.SampleKind.PUT, str(sample.key_expr))

        self._handlers[tag] = on_token
        self.entities.append(
            self.rt.session.liveliness().declare_subscriber(
                self.key(role), self.rt.enqueue(tag), history=True
            )
        )

    def on(self, kind: str, handler: Callable[[Any], None]) -> None:
        """Handle items that the layer's own threads :meth:`post` (a worker's result)."""
        self._handlers[kind] = handler

    def post(self, kind: str, item: Any) -> None:
        """Hand ``item`` to the main loop, from any thread."""
        self.rt.queue.put((kind, item))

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
    def publish(self, role: str, value: msgspec.Struct, schema: str, *chunks: str) -> None:
        """Publish ``value`` on ``role`` (its ``*`` filled with ``chunks``), its schema in the encoding."""
        self.rt.put(self.key(role, *chunks), value, schema)

    def upward(self, role: str, schema: str, period_s: float) -> Upward:
        return Upward(self, role, schema, period_s)


class Upward:
    """A layer's generalized state, going up on one role.

    :meth:`offer` it after every change of what the layer knows: it is
    published at once when ``changed`` (the layer says what counts as a
    change: a location reached, not a progress that creeps on), else only
    when ``period_s`` of real time has passed, so the level above hears of a
    change at once and a late joiner within a period."""

    def __init__(self, link: Link, role: str, schema: str, period_s: float) -> None:
        self.link, self.role, self.schema, self.period_s = link, role, schema, period_s
        self.last: msgspec.Struct | None = None
        self.next_periodic = 0.0
        self.sent = 0

    def due(self) -> bool:
        """A periodic offer would go out now (so a costly state is built only then)."""
        return self.last is None or time.monotonic() >= self.next_periodic

    def offer(self, state: msgspec.Struct, changed: bool = False) -> bool:
        wall = time.monotonic()
        if not (changed or self.last is None or wall >= self.next_periodic):
            return False
        self.next_periodic = wall + self.period_s
        self.last = state
        self.sent += 1
        self.link.publish(self.role, state, self.schema)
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

    def handle(self, kind: str, item: Any) -> None:
        if not self.started:
            self._start()
        self.link.dispatch(kind, item)

    def tick(self) -> None:
        if self.link.rt.clock is None:
            return
        if not self.started:
            self._start()
        self.layer.tick(self.link.now())

    def close(self) -> None:
        self.layer.close()


def build_layer(rt: Runtime, config: LayerConfig, layer: type[L]) -> tuple[Link, L]:
    """Make a layer on a runtime (what :func:`run_layer` does before the token)."""
    link = Link(rt, layer_keys(config.robot, config.keys, type(config).ROLES))
    try:
        return link, layer(link, config)
    except ValueError as exc:  # a setting the config's types cannot check (a start location not on the map)
        raise InputError(Error(code="invalid_config", detail=str(exc), where=config.name)) from None


def run_layer(argv: list[str] | None, layer: type[Layer], prog: str, tick_s: float = 0.05) -> int:
    """Run ``layer`` as a peer process: ``python -m your.module --config JSON``."""

    def build(rt: Runtime, config: LayerConfig) -> _Host:
        return _Host(*build_layer(rt, config, layer))

    return serve(argv, layer.Config, prog, build, tick_s=tick_s)
