"""The roles a layer serves: each a topic of the table and what the layer does on it.

A layer declares its roles with their default keys, taken from the topic
table (``schemas/topics.py``, the one module that knows the key space)::

    ROLES = {
        "above": answers(topics.USER_SERVICE),   # a queryable on srv/user
        "below": asks(topics.TASK_SERVICE),      # it asks srv/tasks
        "below_alive": watches("task"),          # the token alive/task
        "up": publishes(topics.STATUS),          # data/status/*
    }

A deployment file may point any role elsewhere with ``keys = { role = "..." }``;
such a key is relative to the robot's namespace ``opportune/<robot>/`` unless
it starts with ``opportune/``, and ``{robot}`` in it stands for the robot's
name.  The topic (what the key carries) stays the role's: a remapped key is
still typed, recorded with its schema and secured by its role's rules.

Version 0.1 wrote a role as a function of :class:`~opportune.schemas.keys.Keys`
(``"below_state": Keys.nav_pose``, ``"up": lambda k: f"{k.base}/data/moves"``),
with the type given at each use.  Such a role still works until 0.4
(:func:`use_of`, with a DeprecationWarning): a ``Keys`` method brings its row,
a function's key is looked up in the table, and a key the table does not
hold becomes a topic of the layer's own once the layer says its type.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Generic, Literal, TypeVar

import zenoh

from opportune.schemas.keys import ROOT, Keys, split
from opportune.schemas.records import Liveliness
from opportune.schemas.topics import ALIVE, WATCHERS, Topic, topic_of

M = TypeVar("M")  # what a role's topic carries (a queryable: its request)
R = TypeVar("R")  # a queryable's reply

# "legacy": a 0.1 role, whose use is known only when the layer uses it (any that fits its kind)
How = Literal["publish", "subscribe", "answer", "ask", "watch", "legacy"]
WRITES: frozenset[How] = frozenset({"publish", "answer"})
FITS: dict[str, tuple[How, ...]] = {
    "publication": ("publish", "subscribe"), "queryable": ("answer", "ask"), "liveliness": ("watch",),
}  # fmt: skip
# A 0.1 role: a function of the robot's Keys giving the role's key.
OldRole = Callable[[Keys], str]


@dataclass(frozen=True)
class Use(Generic[M, R]):
    """What a layer does on one role: the topic, and publish, subscribe, answer, ask or watch.

    Typed by its topic: a layer that keeps its roles as values (``UP = publishes(topics.STATE)``,
    ``ROLES = {"up": UP}``) and hands them to its link (``link.publish(UP, state)``) has each
    value and handler checked by mypy against the topic's types."""

    topic: Topic[M, R]
    how: How
    peer: str = ""  # watch: whose token by default (alive/<peer>); "" for every peer's
    old: OldRole | None = None  # a 0.1 role: its key, from the robot's Keys

    def __post_init__(self) -> None:
        if self.how != "legacy" and self.how not in FITS[self.topic.kind]:
            raise ValueError(f"one cannot {self.how} {self.topic.name}, a {self.topic.kind}")

    @property
    def hows(self) -> tuple[How, ...]:
        """What the layer may do on the role: its one use, or (a 0.1 role) any that fits."""
        return FITS[self.topic.kind] if self.how == "legacy" else (self.how,)

    def default(self, keys: Keys) -> str:
        if self.how == "watch":
            return keys.alive(self.peer or "*")
        if self.old is not None:
            with warnings.catch_warnings():  # warned once already, when the role was read
                warnings.simplefilter("ignore", DeprecationWarning)
                return self.old(keys)
        return keys.of(self.topic)


def publishes(topic: Topic[M, R]) -> Use[M, R]:
    return Use(topic, "publish")


def subscribes(topic: Topic[M, R]) -> Use[M, R]:
    return Use(topic, "subscribe")


def answers(topic: Topic[M, R]) -> Use[M, R]:
    return Use(topic, "answer")


def asks(topic: Topic[M, R]) -> Use[M, R]:
    return Use(topic, "ask")


def watches(peer: str = "") -> Use[Liveliness, None]:
    return Use(ALIVE, "watch", peer)


def own_topic(role: str, key: str, message: Any = None, schema: str = "") -> Topic:
    """The topic of a 0.1 role whose key the table does not hold: the layer's own, its
    type and schema name those the layer gives when it first uses the role."""
    rest = split(key)
    pattern = rest[1] if rest is not None else key
    if not pattern.startswith("data/"):
        raise ValueError(
            f"role {role!r}: {key!r} is not in the topic table; a 0.1 role outside it must be a publication "
            f"under data/ (write the role as publishes(Topic(...)) instead, docs/layers.md)"
        )
    return Topic(role, pattern, "publication", schema, message, "up", ("layer",), WATCHERS,
                 f"a 0.1 layer's own role {role!r}")  # fmt: skip


def use_of(role: str, given: Use | OldRole) -> Use:
    """A role as ``ROLES`` gives it: a :class:`Use`, or (0.1, deprecated) a function of Keys."""
    if isinstance(given, Use):
        return given
    if not callable(given):
        raise TypeError(f"role {role!r}: {given!r} is neither publishes(topic), subscribes(...), ... nor a function of Keys")
    row: Topic | None = getattr(given, "topic", None)  # a 0.1 Keys method brings its row
    if row is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            key = given(Keys("robot"))
        rest = split(key)
        row = topic_of(rest[1]) if rest is not None else None
        if row is None:
            row = own_topic(role, key)
    new = f"publishes(topics.{row.name.upper()}) or subscribes(...)" if row.kind == "publication" else (
        f"answers(topics.{row.name.upper()}) or asks(...)")  # fmt: skip
    warnings.warn(
        f"role {role!r} as a function of Keys is deprecated since 0.3.0 and goes in 0.4.0: write {new} "
        "(opportune.layer; docs/layers.md)",
        DeprecationWarning,
        stacklevel=4,
    )
    return Use(row, "legacy", old=given)


def resolve(robot: str, key: str) -> str:
    """A deployment file's key for ``robot``: ``data/nav/pose`` -> ``opportune/<robot>/data/nav/pose``."""
    key = key.replace("{robot}", robot).strip("/")
    return key if key == ROOT or key.startswith(f"{ROOT}/") else f"{ROOT}/{robot}/{key}"


def key_problems(given: Mapping[str, str], roles: Mapping[str, Use]) -> list[str]:
    """What is wrong with a deployment file's ``keys``: unknown roles, bad expressions."""
    problems = []
    for role, key in given.items():
        if role not in roles:
            problems.append(
                f"keys.{role}: unknown role; this layer serves {', '.join(sorted(roles)) or 'none'}"
            )
            continue
        try:
            zenoh.KeyExpr(resolve("robot", key))
        except zenoh.ZError as exc:
            reason = str(exc).split(" at /", 1)[0]  # Zenoh appends its source file
            problems.append(f"keys.{role}: {key!r} is not a key expression ({reason})")
    return problems


def layer_keys(robot: str, given: Mapping[str, str], roles: Mapping[str, Use]) -> dict[str, str]:
    """Every role's key expression for ``robot``: the file's where it names one, else the default."""
    keys = Keys(robot)
    return {role: resolve(robot, given[role]) if role in given else use.default(keys) for role, use in roles.items()}
