"""What recordings carry besides the wire messages, and how a layer's own
topics reach a recorder that has never imported the layer.

- :class:`Liveliness`: a token appeared or went (recorded on the token's key);
- :class:`Refused`: an input a peer (or the recorder) would not take: the
  error and the payload's size, never its bytes, so every message of a
  recording validates against its channel's schema;
- :class:`TopicSchema`: a topic a layer brings (docs/layers.md), with its JSON
  Schema, answered on ``schema/<name>`` and published there when the layer starts;
- :class:`Heard`: the peers whose liveliness tokens a peer hears, answered on
  ``srv/heard/<name>``: how a launcher learns that every pair of its peers is
  linked before the mission clock starts (docs/zenoh.md, "A mesh with a pair
  missing").
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from .common import Error, Name, Text, Wire

# A JSON Schema as text: a big type's runs to tens of kilobytes, never megabytes.
SchemaText = Annotated[str, msgspec.Meta(max_length=1_000_000)]


class Liveliness(Wire, frozen=True, kw_only=True):
    """A liveliness token appeared (``alive``) or went away, as recorded."""

    peer: Name
    alive: bool


class Refused(Wire, frozen=True, kw_only=True):
    """An input that did not decode or validate, as a peer refused it."""

    key: Text  # the key expression it arrived on
    peer: Text  # who refused it: a peer's name, or "recorder"
    error: Error
    size_bytes: Annotated[int, msgspec.Meta(ge=0)]
    encoding: Text = ""


class GetSchema(Wire, frozen=True, kw_only=True, tag="schema"):
    """A recorder asks a layer for the JSON Schema of a topic it brings."""


class TopicSchema(Wire, frozen=True, kw_only=True, tag="topic"):
    """A layer's own topic: where it lives, what it carries, the JSON Schema of that."""

    schema: Name  # the schema name its samples carry in their encoding
    key: Text  # the key expression it is published or answered on
    kind: Literal["publication", "queryable"]
    json_schema: SchemaText  # the JSON Schema, as JSON text
    reply_schema: Name | None = None  # a queryable's reply
    reply_json_schema: SchemaText | None = None


class GetHeard(Wire, frozen=True, kw_only=True, tag="get_heard"):
    """A launcher asks a peer which peers it hears (an empty query asks as well)."""


class Heard(Wire, frozen=True, kw_only=True, tag="heard"):
    """The peers of its own robot whose liveliness tokens a peer hears now, itself included; and,
    from a peer that reads other robots' keys (a fleet layer, a recorder of other namespaces), the
    peers it hears in each other robot's namespace."""

    peer: Name  # who answers
    heard: list[Name] = []  # the names of the tokens it holds under alive/ of its robot, sorted
    # None: it watches its own robot's tokens only; else robot -> the names it holds under that
    # robot's alive/, sorted (its own robot not among them)
    others: dict[Name, list[Name]] | None = None
