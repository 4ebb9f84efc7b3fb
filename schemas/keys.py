"""The one place that builds Opportune's key expressions, from the topic table.

Everything of a robot lives under ``opportune/<robot>/``; the rows of
:mod:`.topics` say what lives there (docs/architecture.md shows the table).
A key is built from its row, never written by hand::

    Keys("office").of(topics.STATUS, "t1-GoTo")  # opportune/office/data/status/t1-GoTo
    Keys("office").of(topics.STATUS)             # opportune/office/data/status/* (a subscriber's)
    Keys("office").alive("task")                 # opportune/office/alive/task

Version 0.1 had one method a key (``Keys("office").state()``); they still
work until 0.4, each with a DeprecationWarning naming its row
(``Keys.of(topics.STATE)``), and each carries its row as ``topic`` so that a
0.1 layer's ``ROLES = {"below_state": Keys.nav_pose}`` gets its type.
"""

from __future__ import annotations

import functools
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar, cast

from . import topics
from .names import CHUNK_PATTERN
from .topics import ALIVE, HEARD_SERVICE, SCHEMA_SERVICE, Topic

ROOT = "opportune"
KeyMethod = TypeVar("KeyMethod", bound=Callable[..., str])
# What one chunk of a key may hold (schemas/names.py): no '/', '*', '$', '?', '#' (Zenoh's), no ':'
# (which a schemas.common.Name allows); a deployment file's names (launcher/spec.py, KeyName) are the same.
CHUNK = CHUNK_PATTERN
_CHUNK = re.compile(CHUNK)


def chunk(value: str, what: str) -> str:
    """``value`` if it can stand as one chunk of a key, else a ValueError naming ``what``
    and the first character a key cannot hold."""
    if not _CHUNK.match(value):
        bad = next((c for c in value if not _CHUNK.match(c)), None)
        why = f": {bad!r} cannot be in a key" if bad is not None else ""
        raise ValueError(f"{what} {value!r} is not a valid key chunk{why} (letters, digits, _ . -)")
    return value


def fill(pattern: str, chunks: tuple[str, ...], what: str = "a key chunk") -> str:
    """``chunks`` in the ``*`` of ``pattern`` in order (``data/status/*`` + ``t1`` ->
    ``data/status/t1``): a row's pattern, or a role's key as a deployment file points it."""
    parts = pattern.split("/")
    stars = [k for k, p in enumerate(parts) if p == "*"]
    if len(stars) != len(chunks):
        raise ValueError(f"{pattern} has {len(stars)} '*' to fill, got {len(chunks)}")
    for k, value in zip(stars, chunks, strict=True):
        parts[k] = chunk(value, what)
    return "/".join(parts)


def _warn(old: str, new: str) -> None:
    warnings.warn(f"{old} is deprecated since 0.3.0 and goes in 0.4.0: use {new}", DeprecationWarning, stacklevel=3)


def _was(topic: Topic[Any, Any]) -> Callable[[KeyMethod], KeyMethod]:
    """Version 0.1's ``Keys.<name>()`` for ``topic``'s row: warned, and carrying the row as
    ``topic`` (so that a 0.1 layer's ``ROLES = {"up": Keys.state}`` gets the role's type)."""

    def wrap(method: KeyMethod) -> KeyMethod:
        @functools.wraps(method)
        def old(self: Keys, *args: str) -> str:
            _warn(f"Keys.{method.__name__}()", f"Keys.of(topics.{topic.name.upper()})")
            return method(self, *args)

        old.topic = topic  # type: ignore[attr-defined]
        return cast(KeyMethod, old)

    return wrap


@dataclass(frozen=True)
class Keys:
    """Key expressions of one robot's namespace."""

    robot: str

    def __post_init__(self) -> None:
        chunk(self.robot, "robot name")

    @property
    def base(self) -> str:
        return f"{ROOT}/{self.robot}"

    def of(self, topic: Topic[Any, Any], *chunks: str) -> str:
        """The key of ``topic`` in this namespace; its ``*`` filled with ``chunks`` when given.

        Without chunks, the pattern as it is (what a subscriber declares)."""
        pattern = fill(topic.pattern, chunks, f"a chunk of {topic.name}") if chunks else topic.pattern
        return f"{self.base}/{pattern}"

    def alive(self, peer: str = "*") -> str:
        """A peer's liveliness token, or (``*``) every peer's."""
        return self.of(ALIVE) if peer == "*" else self.of(ALIVE, chunk(peer, "peer name"))

    def schema(self, name: str = "*") -> str:
        """Where a layer answers the JSON Schema of a topic it brings (``schema/<name>``)."""
        return self.of(SCHEMA_SERVICE) if name == "*" else self.of(SCHEMA_SERVICE, name)

    def heard(self, peer: str = "*") -> str:
        """Where a peer answers which peers it hears (``srv/heard/<name>``), or every peer's."""
        return self.of(HEARD_SERVICE) if peer == "*" else self.of(HEARD_SERVICE, chunk(peer, "peer name"))

    def rest(self, key: str) -> str | None:
        """The part of ``key`` after this namespace (``data/pool``), or None if it is not in it."""
        prefix = f"{self.base}/"
        return key[len(prefix) :] if key.startswith(prefix) else None

    def peer_of(self, alive_key: str) -> str:
        """The peer name of a liveliness key of this robot (the last chunk)."""
        prefix = f"{self.base}/alive/"
        if not alive_key.startswith(prefix):
            raise ValueError(f"{alive_key!r} is not a liveliness key of robot {self.robot!r}")
        return alive_key[len(prefix) :]

    # -- version 0.1's one method a key: deprecated, gone in 0.4 ---------------------
    def data(self) -> str:
        _warn("Keys.data()", "Keys.base + '/data/**'")
        return f"{self.base}/data/**"

    @_was(topics.STATUS)
    def status(self, task_id: str = "*") -> str:
        return self.of(topics.STATUS) if task_id == "*" else self.of(topics.STATUS, task_id)

    @_was(topics.POOL)
    def pool(self) -> str:
        return self.of(topics.POOL)

    @_was(topics.SCHEDULE)
    def schedule(self) -> str:
        return self.of(topics.SCHEDULE)

    @_was(topics.STATE)
    def state(self) -> str:
        return self.of(topics.STATE)

    @_was(topics.EVENTS)
    def events(self) -> str:
        return self.of(topics.EVENTS)

    @_was(topics.DECISIONS)
    def decisions(self) -> str:
        return self.of(topics.DECISIONS)

    @_was(topics.WORLD)
    def world(self) -> str:
        return self.of(topics.WORLD)

    @_was(topics.COMMAND)
    def subtask_command(self) -> str:
        return self.of(topics.COMMAND)

    @_was(topics.NAV_GOAL)
    def nav_goal(self) -> str:
        return self.of(topics.NAV_GOAL)

    @_was(topics.NAV_POSE)
    def nav_pose(self) -> str:
        return self.of(topics.NAV_POSE)

    @_was(topics.SOLVE_REQUEST)
    def solve_requests(self) -> str:
        return self.of(topics.SOLVE_REQUEST)

    @_was(topics.SOLVE_REPLY)
    def solve_replies(self) -> str:
        return self.of(topics.SOLVE_REPLY)

    @_was(topics.USER_REQUEST)
    def user_requests(self) -> str:
        return self.of(topics.USER_REQUEST)

    @_was(topics.USER_REPLY)
    def user_replies(self) -> str:
        return self.of(topics.USER_REPLY)

    @_was(topics.ASSIGNMENTS)
    def assignments(self) -> str:
        return self.of(topics.ASSIGNMENTS)

    @_was(topics.USER_SERVICE)
    def user_service(self) -> str:
        return self.of(topics.USER_SERVICE)

    @_was(topics.SOLVE_SERVICE)
    def solve_service(self) -> str:
        return self.of(topics.SOLVE_SERVICE)

    @_was(topics.TASK_SERVICE)
    def task_service(self) -> str:
        return self.of(topics.TASK_SERVICE)

    @_was(topics.CLOCK_SERVICE)
    def clock_service(self) -> str:
        return self.of(topics.CLOCK_SERVICE)


def all_robots_data() -> str:
    """Deprecated (0.1): every robot's publications."""
    _warn("all_robots_data()", "f'{ROOT}/*/data/**'")
    return f"{ROOT}/*/data/**"


def every_robot(topic: Topic[Any, Any]) -> str:
    """``topic``'s keys in every robot's namespace (``opportune/*/alive/*``): a fleet's, a router's."""
    return f"{ROOT}/*/{topic.pattern}"


def split(key: str) -> tuple[str, str] | None:
    """``opportune/<robot>/<rest>`` -> (robot, rest); None for a key outside Opportune's space."""
    parts = key.split("/", 2)
    if len(parts) != 3 or parts[0] != ROOT:
        return None
    return parts[1], parts[2]
