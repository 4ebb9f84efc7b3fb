"""``opportune foxglove``: a running deployment, live in Foxglove (foxglove-sdk's WebSocket server).

It subscribes to the namespace as the recorder does (every key, every
liveliness token), and logs each sample twice over the server: on its own
wire channel (the key, its JSON Schema) and, where one fits, on Foxglove's
well-known channels (``foxglove/log``, ``foxglove/scene``), by the same code
that writes them into recordings.  Foxglove connects to ``ws://HOST:PORT``,
with either name of the protocol (``foxglove.sdk.v1``, ``foxglove.websocket.v1``:
:mod:`.front`).  It only subscribes: the deployment does not notice it.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import zenoh

from opportune.components.domain.building import find_map
from opportune.components.domain.layout import layout
from opportune.components.recorder.channels import Channels, Record, liveliness_record
from opportune.components.recorder.foxglove_scene import LOG_TOPIC, MAP_TOPIC, SCENE_TOPIC, FoxgloveView
from opportune.components.recorder.writer import Heard, Token
from opportune.components.runtime.session import open_session
from opportune.schemas import topics
from opportune.schemas.keys import ROOT, Keys, every_robot

from .front import Front

FOXGLOVE_CHANNELS = {LOG_TOPIC: "foxglove.Log", SCENE_TOPIC: "foxglove.SceneUpdate", MAP_TOPIC: "foxglove.SceneUpdate"}


class Stream:
    """Records to foxglove-sdk channels, one channel a topic, made when first seen."""

    def __init__(self, server_port: int, host: str, name: str, channels: Channels) -> None:
        import foxglove

        self.known = channels  # the recorder's schemas: the wire's, and Foxglove's
        self.foxglove = foxglove
        # the SDK's server on a loopback port of its own; people connect to the front, which
        # speaks both names of the protocol (front.py)
        self.server = foxglove.start_server(name=name, host="127.0.0.1", port=0)
        self.front = Front(host, server_port, int(self.server.port))
        try:
            self.front.start()
        except BaseException:
            self.server.stop()
            raise
        self.channels: dict[str, Any] = {}
        self.sent = 0
        self.counts: dict[str, int] = {}  # topic -> messages logged, said when it stops
        # Foxglove's own channels exist from the start, so a client that connects finds
        # them in the first advertisement (the wire's channels come as their keys are heard)
        for topic, schema in FOXGLOVE_CHANNELS.items():
            self._channel(topic, schema)

    def _channel(self, topic: str, schema_name: str | None) -> Any:
        channel = self.channels.get(topic)
        if channel is None:
            schema = None
            if schema_name is not None:
                data = json.dumps(self.known.schema_json(schema_name)).encode()
                schema = self.foxglove.Schema(name=schema_name, encoding="jsonschema", data=data)
            channel = self.foxglove.Channel(topic, schema=schema, message_encoding="json")
            self.channels[topic] = channel
        return channel

    @property
    def port(self) -> int:
        """Where Foxglove connects: the front's port."""
        return self.front.port

    def log(self, record: Record) -> None:
        self._channel(record.topic, record.schema).log(record.data, log_time=record.log_time_ns)
        self.sent += 1
        self.counts[record.topic] = self.counts.get(record.topic, 0) + 1

    def stop(self) -> None:
        self.front.stop()
        self.server.stop()


# a fleet's view: every robot's namespace, and every robot's peers
FLEET_KEYS = [f"{ROOT}/**"]
FLEET_ALIVE = [every_robot(topics.ALIVE)]


def stream(
    robot: str,
    connect: Sequence[str],
    stop: threading.Event,
    *,
    port: int = 8765,
    host: str = "127.0.0.1",
    map_name: str = "office",
    profile: str = "client",
    credentials: str = "",
    identity: str = "recorder",
    keys: Sequence[str] = (),
    alive: Sequence[str] = (),
    ready: Callable[[Stream], None] = lambda s: None,
) -> int:
    inbox: queue.SimpleQueue[Heard | Token] = queue.SimpleQueue()  # what the callbacks hand the loop
    view = FoxgloveView(layout(find_map(map_name)) if map_name else None, map_every_s=1.0)
    channels = Channels(robot)
    out = Stream(port, host, f"opportune {robot}", channels)
    try:
        with open_session(profile, connect=list(connect), credentials=credentials, identity=identity) as session:
            subs = [session.declare_subscriber(k, lambda s: inbox.put(Heard(str(s.key_expr), str(s.encoding),
                                                                            s.payload.to_bytes(), time.time_ns(), None)))
                    for k in (keys or [f"{Keys(robot).base}/**"])]  # fmt: skip
            subs += [session.liveliness().declare_subscriber(
                         k, lambda s: inbox.put(Token(str(s.key_expr), s.kind == zenoh.SampleKind.PUT, time.time_ns())),
                         history=True)
                     for k in (alive or [Keys(robot).alive()])]  # fmt: skip
            ready(out)
            while not stop.is_set():
                try:
                    item = inbox.get(timeout=0.1)
                except queue.Empty:
                    continue
                if isinstance(item, Heard):  # checked as the recorder checks it: a bad payload goes out as its refusal
                    record = channels.sample(item.key, item.encoding, item.payload, item.log_ns, None)
                    if record is None:
                        continue  # a layer's own schema, not told to a live stream: it is in the recording
                else:
                    record = liveliness_record(item.key, item.alive, item.log_ns)
                out.log(record)
                for extra in view.records(record):
                    out.log(extra)
            for s in subs:
                s.undeclare()
    finally:
        out.stop()
        said = ", ".join(f"{t} {n}" for t, n in sorted(out.counts.items()))
        print(f"foxglove: stopped after {out.sent} messages ({said})", flush=True)
    return 0
