"""The layer API: what a layer of one's own may rely on (docs/layers.md).

``__all__`` below is the supported surface.  A name in it keeps its meaning
within a version; one that is replaced keeps working for one more version,
with a DeprecationWarning saying what replaces it, and every change of this
surface raises the version and says so in CHANGELOG.md.  Everything else
under ``opportune.components`` is the product's own and may change at any
release.

A layer imports from here alone (the message types it carries come from
``opportune.schemas``)::

    from opportune.layer import Layer, LayerConfig, Link, publishes, run_layer, subscribes, topics
"""

from __future__ import annotations

from opportune.components.layer.api import Inbox, Layer, LayerConfig, Link, Upward, build_layer, run_layer
from opportune.components.layer.roles import (
    Use,
    answers,
    asks,
    layer_keys,
    publishes,
    resolve,
    subscribes,
    watches,
)
from opportune.components.layer.testing import FakeSession, MockLayer
from opportune.schemas import topics
from opportune.schemas.common import Error
from opportune.schemas.keys import Keys
from opportune.schemas.topics import Topic, publication

__all__ = [
    # a layer, its config and its link to the levels around it
    "Layer", "LayerConfig", "Link", "Upward", "Inbox", "run_layer", "build_layer",
    # its roles: each a topic and what the layer does there
    "Use", "publishes", "subscribes", "answers", "asks", "watches", "resolve", "layer_keys",
    # the topics: the table's rows, and a layer's own
    "topics", "Topic", "publication", "Keys", "Error",
    # a layer's glue driven in a unit test, without processes or a network
    "MockLayer", "FakeSession",
]  # fmt: skip
