"""Opening a recording with the official reader, also one cut by a crash.

A finished recording has a summary (chunk indexes, statistics); the indexed
``make_reader`` reads it in log-time order.  A recording cut by a crash ends
inside a chunk, with no summary: then the records are read one by one from
the start (``StreamReader``) up to the first incomplete one, and the
recording says where it was cut.  A file that is missing, is not MCAP, or is
damaged before its first message is an :class:`RecordingError` naming the
file and what is wrong (exit code 2 on the command line).
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from opportune.components.errors import InputError
from opportune.schemas.common import Error

MAGIC = b"\x89MCAP0\r\n"


class RecordingError(InputError):
    """A recording that cannot be read: missing, not MCAP, damaged."""


@dataclass(frozen=True)
class Recorded:
    topic: str
    schema: str | None  # the channel's schema name
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    def json(self) -> Any:
        return json.loads(self.data)


@dataclass
class Recording:
    path: Path
    messages: list[Recorded]  # in log-time order
    metadata: dict[str, dict[str, str]]
    schemas: dict[str, dict[str, Any]]  # schema name -> its JSON Schema
    channels: dict[str, str | None]  # topic -> schema name
    complete: bool = True  # False: cut (no summary); ``problem`` says where
    problem: str = ""
    encodings: dict[str, str] = field(default_factory=dict)  # topic -> message encoding

    @property
    def robot(self) -> str:
        return self.metadata.get("opportune", {}).get("robot", "")

    @property
    def deployment(self) -> str:
        return self.metadata.get("opportune", {}).get("deployment", "")

    def clock(self) -> tuple[float, float] | None:
        """The recorded run's mission clock (epoch, speed), when it had started."""
        c = self.metadata.get("clock")
        return (float(c["epoch"]), float(c["speed"])) if c else None

    def mission_s(self, log_time_ns: int) -> float:
        """Mission time of a log time (seconds since the first message if no clock)."""
        clock = self.clock()
        if clock is None:
            first = self.messages[0].log_time_ns if self.messages else log_time_ns
            return (log_time_ns - first) / 1e9
        epoch, speed = clock
        return max(0.0, (log_time_ns / 1e9 - epoch) * speed)

    def on(self, suffix: str) -> list[Recorded]:
        """Messages whose key ends with ``/<suffix>`` (``data/state``), in order."""
        return [m for m in self.messages if m.topic.endswith("/" + suffix)]


def _error(path: Path, code: str, detail: str) -> RecordingError:
    return RecordingError(Error(code=code, detail=detail, where=str(path)))


def read_recording(path: Path) -> Recording:
    if not path.is_file():
        raise _error(path, "file_not_found", "no such recording")
    try:
        with open(path, "rb") as f:
            magic = f.read(len(MAGIC))
    except OSError as exc:
        raise _error(path, "unreadable_file", str(exc)) from None
    if magic != MAGIC:
        raise _error(path, "not_mcap", f"not an MCAP file (it starts with {magic[:8]!r}, not the MCAP magic)")
    try:
        with open(path, "rb") as f:
            return _indexed(path, f)
    except _NoSummary:
        pass
    except OSError as exc:
        raise _error(path, "unreadable_file", str(exc)) from None
    except (McapError, struct.error, ValueError) as exc:  # the reader, on bytes it cannot parse
        detail = f"an MCAP file damaged near its start ({type(exc).__name__}: {exc or 'too short'})"
        raise _error(path, "damaged_recording", detail) from None
    with open(path, "rb") as f:
        return _linear(path, f)


class _NoSummary(Exception):
    pass


def _indexed(path: Path, f: Any) -> Recording:
    reader = make_reader(f)
    reader.get_header()  # raises InvalidMagic for a file that is not MCAP
    try:
        summary = reader.get_summary()
    except Exception:  # a cut file ends without a footer: read it linearly
        raise _NoSummary from None
    if summary is None:
        raise _NoSummary
    rec = _empty(path)
    for schema in summary.schemas.values():
        rec.schemas[schema.name] = json.loads(schema.data) if schema.data else {}
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        rec.channels[channel.topic] = schema.name if schema else None
        rec.encodings[channel.topic] = channel.message_encoding
    for meta in reader.iter_metadata():
        rec.metadata[meta.name] = dict(meta.metadata)
    for schema, channel, message in reader.iter_messages(log_time_order=True):
        rec.messages.append(_message(schema, channel, message))
    return rec


def _linear(path: Path, f: Any) -> Recording:
    rec = _empty(path)
    rec.complete = False
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    try:
        for record in StreamReader(f).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
                rec.schemas[record.name] = json.loads(record.data) if record.data else {}
            elif isinstance(record, Channel):
                channels[record.id] = record
                s = schemas.get(record.schema_id)
                rec.channels[record.topic] = s.name if s else None
                rec.encodings[record.topic] = record.message_encoding
            elif isinstance(record, Metadata):
                rec.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                rec.messages.append(_message(schemas.get(channel.schema_id), channel, record))
    except Exception as exc:  # the tail of a cut file: keep every complete record before it
        where = f"after byte {f.tell()}" if not f.closed else ""
        rec.problem = f"the recording is cut {where} ({type(exc).__name__}: {exc}); read {len(rec.messages)} messages up to its last complete chunk"
    else:
        rec.problem = "the recording has no summary (not closed cleanly); every chunk was read"
    if not rec.messages and not rec.metadata:
        raise _error(path, "damaged_recording", rec.problem or "no records")
    rec.messages.sort(key=lambda m: m.log_time_ns)
    return rec


def _empty(path: Path) -> Recording:
    return Recording(path=path, messages=[], metadata={}, schemas={}, channels={})


def _message(schema: Schema | None, channel: Channel, message: Message) -> Recorded:
    return Recorded(
        topic=channel.topic,
        schema=schema.name if schema else None,
        log_time_ns=message.log_time,
        publish_time_ns=message.publish_time,
        data=bytes(message.data),
    )
