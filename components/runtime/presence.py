"""Which peers of its robot a peer hears, answered to a launcher that asks.

Zenoh peers relay nothing for one another: two peers of a mesh exchange
messages only over a link of their own, and a link that never opened (both
ends' handshakes colliding, a firewall) leaves each of them deaf to the
other while both look alive to the launcher, to which each is linked.  What
a peer hears is what matters, so each peer keeps the liveliness tokens it
holds under ``alive/`` of its robot (a watch with history, kept as a set by
the callback) and answers ``srv/heard/<name>`` with their names
(:class:`~opportune.schemas.records.Heard`).  A peer that reads keys outside
its own robot's namespace (a fleet layer asks each robot's layers; a recorder
of other namespaces records them) watches every robot's tokens instead and
says, besides, whom it hears in each other namespace: a link it lacks there loses a quote, or a
robot's data in the recording.  The launcher asks once every token is up and
before the mission clock starts (components/launcher/mesh.py).

The launcher asks while the peer still waits for the mission epoch, before
its main loop runs, so the queries have a queue of their own, answered by
:meth:`Presence.answer` from both places (a Zenoh callback must not reply
itself: docs/zenoh.md).
"""

from __future__ import annotations

import logging
import queue
import threading
from typing import Any

import zenoh

from opportune.schemas.codec import DecodeError
from opportune.schemas.keys import ROOT, Keys
from opportune.schemas.records import Heard
from opportune.schemas.topics import HEARD_SERVICE

from .wire import Answerer

log = logging.getLogger("opportune.peer")


class Presence:
    """A peer's view of its robot's liveliness tokens, and its answers on ``srv/heard/<name>``."""

    def __init__(self, session: zenoh.Session, keys: Keys, name: str, every_robot: bool = False) -> None:
        self.name, self.keys, self.every_robot = name, keys, every_robot
        self._heard: set[tuple[str, str]] = set()  # (robot, peer)
        self._lock = threading.Lock()  # the token callback's thread against the answering one
        self._queries: queue.Queue[zenoh.Query] = queue.Queue()
        self._answerer = Answerer(keys.heard(name), HEARD_SERVICE)
        self._entities: list[Any] = [
            session.liveliness().declare_subscriber(
                f"{ROOT}/*/alive/*" if every_robot else keys.alive(), self._on_token, history=True
            ),
            session.declare_queryable(self._answerer.key, self._queries.put),
        ]

    def _on_token(self, sample: zenoh.Sample) -> None:  # a Zenoh callback: a set's update only
        parts = str(sample.key_expr).split("/")  # opportune/<robot>/alive/<name>
        if len(parts) != 4 or parts[2] != "alive":
            return
        held = (parts[1], parts[3])
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._heard.add(held)
            else:
                self._heard.discard(held)

    def heard(self) -> list[str]:
        """The names of its own robot's tokens held now, sorted."""
        with self._lock:
            return sorted(name for robot, name in self._heard if robot == self.keys.robot)

    def others(self) -> dict[str, list[str]] | None:
        """Robot -> the names of its tokens held now, for every other robot (None: not watched)."""
        if not self.every_robot:
            return None
        found: dict[str, list[str]] = {}
        with self._lock:
            for robot, name in sorted(self._heard):
                if robot != self.keys.robot:
                    found.setdefault(robot, []).append(name)
        return found

    def answer(self) -> None:
        """Answer every query waiting (never blocks on an empty queue)."""
        while True:
            try:
                query = self._queries.get_nowait()
            except queue.Empty:
                return
            try:
                if query.payload is not None:  # an empty query asks as well as a GetHeard
                    self._answerer.request(query)
                self._answerer.reply(query, Heard(peer=self.name, heard=self.heard(), others=self.others()))
            except DecodeError as exc:
                self._answerer.reply_error(query, exc.error)
            except zenoh.ZError as exc:  # the session closing under it, or the asker gone
                log.debug("srv/heard: could not reply: %s", exc)
            finally:
                del query  # a query is answered when its last reference goes

    def close(self) -> None:
        self.answer()
        for entity in self._entities:
            entity.undeclare()
        self._entities = []
