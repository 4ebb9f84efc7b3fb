"""Every pair of a launch's peers linked, before the mission clock starts.

Zenoh peers relay nothing for one another (docs/zenoh.md, "A mesh with a
pair missing"): each is linked to the launcher, whose session sees every
liveliness token, but two peers whose own link never opened do not hear
each other, and the first sign of it used to come much later, as a task
layer's "solve failed: nothing serves it".  So once every token is up the
launcher asks each peer which peers of its robot it hears
(``srv/heard/<name>``, components/runtime/presence.py) until every peer hears
every other of its namespace, restarts the peer that most pairs miss once
halfway through the wait (a fresh process gossips and links again), and
then fails with the pairs that are still missing.  A peer that reads keys
outside its own robot's namespace (a fleet layer, a recorder of other
namespaces: it says so by answering whom it hears in the other namespaces
too) must hear every peer of the launch, whatever its namespace: without the
link a fleet's quotes from that robot's layers, or that robot's data in the
recording, are lost.  A peer that never answers (a process of an older
release) is not judged, but the others must hear it.

The pure part (:func:`gaps`, :func:`to_restart`, :func:`describe`) is
unit-tested without Zenoh; :func:`ask_heard` is the one Zenoh call.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass

import zenoh

from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.keys import Keys
from opportune.schemas.records import GetHeard, Heard

from .supervisor import label_of

# How long the launcher waits for a whole mesh; halfway through, the one restart.
MESH_TIMEOUT_S = 10.0
# How long one round of asking waits for replies (every peer answers in milliseconds).
ASK_TIMEOUT_S = 1.0


@dataclass(frozen=True)
class Gap:
    """A peer that does not hear some of the others of its namespace."""

    peer: str
    unheard: tuple[str, ...]


def gaps(
    namespaces: Mapping[str, str], heard: Mapping[str, Collection[str]], spanning: Collection[str] = ()
) -> list[Gap]:
    """For each peer that answered (``heard``: label -> the labels it hears), the peers of its
    namespace (``namespaces``: label -> robot) it does not hear, in the launch's order; for a
    peer of ``spanning`` (it reads other robots' keys), the peers of every namespace."""
    found = []
    for label, robot in namespaces.items():
        if label not in heard:
            continue  # no answer: nothing known of what it hears
        every = label in spanning
        unheard = tuple(o for o, r in namespaces.items()
                        if o != label and (every or r == robot) and o not in heard[label])  # fmt: skip
        if unheard:
            found.append(Gap(label, unheard))
    return found


def to_restart(found: list[Gap], kinds: Mapping[str, str]) -> str | None:
    """The peer in the most missing pairs (at either end), the recorder last (a restart splits
    its file); among equals the latest in the launch's order. None when nothing is missing."""
    count: dict[str, int] = {}
    for gap in found:
        count[gap.peer] = count.get(gap.peer, 0) + len(gap.unheard)
        for other in gap.unheard:
            count[other] = count.get(other, 0) + 1
    if not count:
        return None
    order = {label: i for i, label in enumerate(kinds)}
    return max(count, key=lambda p: (kinds.get(p) != "recorder", count[p], order.get(p, -1)))


def describe(found: list[Gap], after_s: float, profile: str) -> str:
    """The launch error for the pairs still missing."""
    lines = [f"peer {g.peer} does not hear {', '.join(g.unheard)}" for g in found]
    return (
        f"the peers are not all linked after {after_s:.0f} s (Zenoh profile {profile!r}):\n  "
        + "\n  ".join(lines)
        + "\nZenoh peers relay nothing for one another, so each pair needs a link of its own and a "
        "pair without one never hears each other (docs/zenoh.md, 'A mesh with a pair missing')"
    )


def _label(robot: str, name: str, own: str) -> str | None:
    """The label of ``robot``'s peer ``name``, or None for names no key's chunk can be (a token of
    someone else's on the network: a Heard's names may hold a ``:``, a key's chunk may not)."""
    try:
        return label_of(Keys(robot).alive(name), own)
    except ValueError:
        return None


def ask_heard(session: zenoh.Session, robots: Collection[str], own: str) -> tuple[dict[str, set[str]], set[str]]:
    """Ask every peer of ``robots``' namespaces what it hears: label -> the labels it hears
    (labels as the supervisor's: ``<name>`` in ``own``'s namespace, ``<robot>/<name>`` in another),
    and the labels of those that watch every robot's tokens (they said whom they hear in the others)."""
    heard: dict[str, set[str]] = {}
    spanning: set[str] = set()
    for robot in robots:
        replies = session.get(
            Keys(robot).heard(),
            payload=encode(GetHeard()),
            timeout=ASK_TIMEOUT_S,
            consolidation=zenoh.ConsolidationMode.NONE,
        )
        for reply in replies:
            if reply.ok is None:
                continue
            try:
                answer = decode(reply.ok.payload.to_bytes(), Heard)
            except DecodeError:
                continue  # not ours to judge: a peer that answers nonsense is heard or not by the others
            label = _label(robot, answer.peer, own)
            if label is None:
                continue
            pairs = [(robot, n) for n in answer.heard] + [(r, n) for r, ns in (answer.others or {}).items() for n in ns]
            heard[label] = {found for r, n in pairs if (found := _label(r, n, own)) is not None}
            if answer.others is not None:
                spanning.add(label)
    return heard, spanning
