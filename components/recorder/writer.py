"""The MCAP file of a recording, and the thread that writes it.

MCAP as Foxglove and the official readers want it (docs/zenoh.md): schema encoding
``jsonschema`` with an object at the top, message encoding ``json``, zstd
chunks, an index and a summary written by ``finish()`` on a clean stop.

A recording cut by a crash must stay readable up to its last chunk, so chunks
are small and the file is flushed at least every ``flush_s``: the loss on a
kill is the last fraction of a second, and every complete chunk before it
reads back (:mod:`opportune.components.replay.reading` falls back to a linear scan without the summary).

:class:`ThreadedWriter` is what a Zenoh callback talks to: ``offer`` only puts
a tuple on a queue (no encoding, no file I/O in a callback), a writer thread
drains the queue in batches, so a burst never stalls the session.
"""

from __future__ import annotations

import contextlib
import json
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

import zenoh
from mcap.writer import CompressionType, Writer

from opportune.components import __version__
from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.records import TopicSchema

from .channels import Channels, Record, liveliness_record

log = logging.getLogger("opportune.recorder")

CHUNK_BYTES = 64 * 1024  # small: a crash loses at most one chunk
FLUSH_S = 0.5
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class RecordingFile:
    """One MCAP file: register schemas and channels as they first appear, add messages."""

    def __init__(
        self,
        path: Path,
        metadata: dict[str, str],
        chunk_bytes: int = CHUNK_BYTES,
        schema_json: Callable[[str], dict[str, Any]] | None = None,
        compression: str = "zstd",
    ) -> None:
        self.path = path
        self.schema_json = schema_json or Channels("recorder").schema_json
        path.parent.mkdir(parents=True, exist_ok=True)
        self._stream: IO[bytes] = open(path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._stream, chunk_size=chunk_bytes, compression=COMPRESSIONS[compression])
        self._writer.start(profile="", library=f"opportune {__version__}")
        self._writer.add_metadata("opportune", metadata)
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str | None, str], int] = {}
        self._sequence: dict[int, int] = {}
        self.messages = 0
        self.closed = False
        self._writer.flush()  # the header and metadata are on disk at once

    def _channel(self, record: Record) -> int:
        key = (record.topic, record.schema, record.message_encoding)
        channel = self._channels.get(key)
        if channel is None:
            schema_id = 0  # schema-less (none is written so: refused instead, see channels.py)
            if record.schema is not None:
                schema_id = self._schemas.get(record.schema, 0)
                if not schema_id:
                    data = json.dumps(self.schema_json(record.schema)).encode()
                    schema_id = self._writer.register_schema(record.schema, "jsonschema", data)
                    self._schemas[record.schema] = schema_id
            channel = self._writer.register_channel(record.topic, record.message_encoding, schema_id)
            self._channels[key] = channel
            self._sequence[channel] = 0
        return channel

    def add(self, record: Record) -> None:
        channel = self._channel(record)
        self._sequence[channel] += 1
        self._writer.add_message(
            channel,
            log_time=record.log_time_ns,
            publish_time=record.publish_time_ns,
            data=record.data,
            sequence=self._sequence[channel],
        )
        self.messages += 1

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def flush(self) -> None:
        self._writer.flush()

    @property
    def size(self) -> int:
        """Bytes in the file so far (what a split by size weighs)."""
        return self._stream.tell()

    def close(self) -> None:
        """Write the index and the summary: the file is complete."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
        finally:
            self._stream.close()

    def abandon(self) -> None:
        """Close without a summary (the disk is full: finishing would fail too); the
        file reads up to its last complete chunk, as a recorder killed leaves it."""
        if self.closed:
            return
        self.closed = True
        with contextlib.suppress(OSError):  # the buffered tail did not fit: the file is cut there
            self._stream.close()


# What a callback hands the writer thread: one type each, matched on the type, never on a kind's name.
@dataclass(frozen=True)
class Heard:
    """A sample, as it came (its payload checked by the writer thread, channels.py)."""

    key: str
    encoding: str
    payload: bytes
    log_ns: int
    publish_ns: int | None


@dataclass(frozen=True)
class Token:
    """A liveliness token appeared (``alive``) or went."""

    key: str
    alive: bool
    log_ns: int


@dataclass(frozen=True)
class Told:
    """A layer's answer on ``schema/<name>``: a :class:`TopicSchema`, to decode."""

    payload: bytes
    log_ns: int


@dataclass(frozen=True)
class Untold:
    """No layer answered for schema ``name`` in time."""

    name: str


@dataclass(frozen=True)
class Meta:
    """A metadata record, written in turn."""

    name: str
    data: dict[str, str]


Item = Heard | Token | Told | Untold | Meta


class Sink(Protocol):
    """Where a :class:`ThreadedWriter` writes: one :class:`RecordingFile`, or a rotation of
    them (rotation.py, which builds on this module: so it is named by what it does here)."""

    messages: int

    @property
    def schema_json(self) -> Callable[[str], dict[str, Any]] | None: ...
    @schema_json.setter
    def schema_json(self, fn: Callable[[str], dict[str, Any]]) -> None: ...

    def add(self, record: Record) -> None: ...
    def metadata(self, name: str, data: dict[str, str]) -> None: ...
    def flush(self) -> None: ...
    def close(self) -> None: ...


class ThreadedWriter:
    """A queue in front of a :class:`RecordingFile`, drained by one thread.

    ``channels`` says what each sample becomes; ``ask(robot, name)`` asks the
    layers for a schema no one has told yet (without waiting: the answer comes
    back through :meth:`told`, or :meth:`not_told` when none came in time)."""

    def __init__(
        self,
        file: Sink,
        flush_s: float = FLUSH_S,
        channels: Channels | None = None,
        ask: Callable[[str, str], None] | None = None,
        foxglove: Any = None,
    ) -> None:
        self.file = file
        # a FoxgloveView (recorder/foxglove_scene.py): Foxglove's records of each wire record
        self.foxglove = foxglove
        self.channels = channels or Channels("recorder")
        self.file.schema_json = self.channels.schema_json
        self.ask = ask
        self.flush_s = flush_s
        self.queue: queue.SimpleQueue[Item | None] = queue.SimpleQueue()
        self.received = 0  # taken off the queue (counted by the writer thread: no lock needed)
        self.failed = 0  # records that could not be written (logged)
        self._thread = threading.Thread(target=self._drain, name="mcap-writer", daemon=True)
        self._thread.start()

    # -- called from Zenoh callbacks: hand over only -------------------------
    def offer(self, item: Item) -> None:
        self.queue.put(item)

    def on_sample(self, sample: Any) -> None:
        stamp = sample.timestamp
        publish_ns = int(stamp.get_time().timestamp() * 1e9) if stamp is not None else None
        self.offer(Heard(str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes(), time.time_ns(), publish_ns))

    def on_liveliness(self, sample: Any) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        self.offer(Token(str(sample.key_expr), alive, time.time_ns()))

    def told(self, payload: bytes) -> None:
        """A layer's answer on ``schema/<name>`` (a :class:`TopicSchema`), from any thread."""
        self.offer(Told(payload, time.time_ns()))

    def not_told(self, name: str) -> None:
        """No layer answered for ``name`` in time, from any thread."""
        self.offer(Untold(name))

    def metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record, written in turn by the writer thread (the file is not shared)."""
        self.queue.put(Meta(name, dict(data)))

    # -- the writer thread ---------------------------------------------------
    def _drain(self) -> None:
        last_flush = time.monotonic()
        while True:
            try:
                batch = [self.queue.get(timeout=self.flush_s)]
            except queue.Empty:
                batch = []  # nothing arrived: only flush
            # take what is already queued before looking at the clock
            while batch and batch[-1] is not None and len(batch) < 4096:
                try:
                    batch.append(self.queue.get_nowait())
                except queue.Empty:
                    break
            for item in batch:
                if item is None:  # close(): everything before it is written
                    self.file.flush()
                    return
                self._write(item)
            if time.monotonic() - last_flush >= self.flush_s:
                self.file.flush()
                last_flush = time.monotonic()

    def _records(self, item: Heard | Token | Told | Untold) -> list[Record]:
        match item:
            case Heard():
                record = self.channels.sample(item.key, item.encoding, item.payload, item.log_ns, item.publish_ns,
                                              self.ask)  # fmt: skip
                return [record] if record is not None else []
            case Told():
                try:
                    return self.channels.learn(decode(item.payload, TopicSchema), item.log_ns)
                except DecodeError as exc:
                    log.warning("a layer's schema answer does not decode: %s", exc)
                    return []
            case Untold():
                return self.channels.not_told(item.name)
            case Token():
                return [liveliness_record(item.key, item.alive, item.log_ns)]

    def _write(self, item: Item) -> None:
        if isinstance(item, Heard | Token):
            self.received += 1
        try:
            if isinstance(item, Meta):
                self.file.metadata(item.name, item.data)
                return
            for record in self._records(item):
                self.file.add(record)
                if self.foxglove is not None:
                    for extra in self.foxglove.records(record):
                        self.file.add(extra)
        except Exception:
            self.failed += 1
            where = (item.key if isinstance(item, Heard | Token) else item.name if isinstance(item, Untold | Meta)
                     else "a schema answer")  # fmt: skip
            log.exception("could not record a message on %s (failure %d)", where, self.failed)

    @property
    def written(self) -> int:
        return self.file.messages

    def close(
        self, timeout_s: float = 30.0, then: Callable[[Any], None] | None = None
    ) -> None:
        """Write what is queued, then finish the file (``then`` adds last metadata first)."""
        self.queue.put(None)
        self._thread.join(timeout=timeout_s)
        if self._thread.is_alive():
            log.error("the writer did not drain its queue within %.0f s; closing what is written", timeout_s)
        if then is not None:
            then(self.file)
        self.file.close()
