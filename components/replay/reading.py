"""Opening a recording with the official reader, also one cut by a crash or damaged.

A finished recording has a summary (chunk indexes, statistics); the indexed
``make_reader`` reads it in log-time order, every chunk's CRC checked.  When
that fails (a chunk damaged, bytes overwritten), or the file has no summary
(cut by a crash: it ends inside a chunk), the records are walked one by one
from the start instead, each chunk decompressed and CRC-checked on its own:
every whole chunk is read, a damaged one is skipped and counted (the walk
goes on at the next chunk, found from the summary's chunk index or, without
one, by looking for the next record that reads as a chunk), and the
recording says what it skipped and where (:attr:`Recording.problem`).  A
file that is missing, is not MCAP, or has nothing readable is a
:class:`RecordingError` naming the file and what is wrong (exit code 2 on the
command line); anything less is read and said.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from opportune.components.errors import InputError
from opportune.components.recorder.bounds import name_of, parts_of, recordings_in
from opportune.schemas.common import Error, ErrorCode
from opportune.schemas.keys import split
from opportune.schemas.topics import Topic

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
    problem: str = ""  # what was not read whole: a cut, damaged chunks skipped ("" when all of it was)
    damaged_chunks: int = 0  # damaged chunks (or stretches of bytes) skipped
    encodings: dict[str, str] = field(default_factory=dict)  # topic -> message encoding
    files: list[Path] = field(default_factory=list)  # the files read, in order (a split recording's several)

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
        """Messages whose key ends with ``/<suffix>`` (``data/status/t1``), in order."""
        return [m for m in self.messages if m.topic.endswith("/" + suffix)]

    def of(self, topic: Topic) -> list[Recorded]:
        """Messages on one row of the topic table (in any namespace), in order."""
        return [m for m in self.messages if (rest := split(m.topic)) is not None and topic.matches(rest[1])]


def _error(path: Path, code: ErrorCode, detail: str) -> RecordingError:
    return RecordingError(Error(code=code, detail=detail, where=str(path)))


def recording_files(path: Path) -> list[Path]:
    """The files of the recording ``path`` names: a file and the other files of its
    recording beside it, or the one recording in a folder."""
    if path.is_dir():
        found = recordings_in(path.glob("*.mcap"))
        if not found:
            raise _error(path, "file_not_found", "no recording (.mcap file) in this folder")
        if len(found) > 1:
            names = ", ".join(list(found)[:5]) + (", ..." if len(found) > 5 else "")
            raise _error(
                path, "not_a_file",
                f"this folder holds {len(found)} recordings ({names}): name one of its files",
            )  # fmt: skip
        return next(iter(found.values()))
    name, _ = name_of(path)
    siblings = parts_of(path.parent.glob("*.mcap"), name) if path.parent.is_dir() else []
    if path.is_file() and path not in siblings:
        return [path]  # not named as the recorder names files (x.mcap.bak...): that file alone
    return siblings or [path]  # none: the missing file is named by read_file


def read_recording(path: Path) -> Recording:
    """A recording, from one of its files or its folder; a split one as one (its files joined)."""
    files = recording_files(path)
    if len(files) == 1:
        return read_file(files[0])
    parts: list[Recording] = []
    unreadable: list[str] = []
    for f in files:
        try:
            parts.append(read_file(f))
        except RecordingError as exc:  # one file lost (a stop when the disk was full): the others still read
            unreadable.append(f"{f.name}: {exc}")
    if not parts:
        raise _error(path, "damaged_recording", "no file of it reads: " + "; ".join(unreadable))
    return _joined(parts, unreadable)


def _joined(parts: list[Recording], unreadable: list[str]) -> Recording:
    """The files of one recording as one: messages in log-time order, every channel,
    the metadata (each file repeats ``opportune`` and ``clock``; the last says how it ended)."""
    rec = _empty(parts[0].path)
    rec.files = []
    for p in parts:
        rec.files += p.files
        rec.messages += p.messages
        rec.schemas.update(p.schemas)
        rec.channels.update(p.channels)
        rec.encodings.update(p.encodings)
        for name, data in p.metadata.items():
            if name in ("opportune", "clock"):
                rec.metadata.setdefault(name, data)
            else:
                rec.metadata[name] = data  # "recording": the last file's, written at a clean stop
        rec.damaged_chunks += p.damaged_chunks
    rec.complete = all(p.complete for p in parts)
    said = [f"{p.path.name}: {p.problem}" for p in parts if p.problem]
    said += [f"unreadable, skipped: {u}" for u in unreadable]
    rec.problem = "; ".join(said)
    rec.messages.sort(key=lambda m: m.log_time_ns)
    return rec


def read_file(path: Path) -> Recording:
    """One MCAP file on its own."""
    if not path.is_file():
        raise _error(path, "file_not_found", "no such recording")
    try:
        with open(path, "rb") as f:
            magic = f.read(len(MAGIC))
    except OSError as exc:
        raise _error(path, "unreadable_file", str(exc)) from None
    if magic != MAGIC:
        raise _error(path, "not_mcap", f"not an MCAP file (it starts with {magic[:8]!r}, not the MCAP magic)")
    summary = None
    try:
        with open(path, "rb") as f:
            return _indexed(path, f)
    except _Damaged as exc:
        summary = exc.summary
    except OSError as exc:
        raise _error(path, "unreadable_file", str(exc)) from None
    except Exception:  # no summary, or bytes the reader cannot parse (zstd, struct, ...): walk them
        pass
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise _error(path, "unreadable_file", str(exc)) from None
    return _walk(path, data, summary)


class _NoSummary(Exception):
    pass


class _Damaged(Exception):
    """The indexed reader failed inside the data: walk the records instead."""

    def __init__(self, summary: Any) -> None:
        self.summary = summary


def _indexed(path: Path, f: Any) -> Recording:
    reader = make_reader(f, validate_crcs=True)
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
        named = summary.schemas.get(channel.schema_id)
        rec.channels[channel.topic] = named.name if named else None
        rec.encodings[channel.topic] = channel.message_encoding
    try:
        for meta in reader.iter_metadata():
            rec.metadata[meta.name] = dict(meta.metadata)
        for of, channel, message in reader.iter_messages(log_time_order=True):
            rec.messages.append(_message(of, channel, message))
    except Exception:  # a damaged chunk (CRC, zstd, a record that does not parse)
        raise _Damaged(summary) from None
    return rec


# Opcodes of the records that may stand in the data section (the MCAP spec).
_DATA_OPCODES = {
    Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK, Opcode.MESSAGE_INDEX,
    Opcode.ATTACHMENT, Opcode.METADATA, Opcode.DATA_END, Opcode.FOOTER,
}  # fmt: skip
_COMPRESSIONS = {"", "zstd", "lz4"}


@dataclass
class _Walk:
    """What the record walk found, before it becomes a :class:`Recording`."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: int = 0
    bad: list[str] = field(default_factory=list)  # each damaged stretch: where and why
    orphans: int = 0  # messages of a channel whose record was lost
    cut: str = ""  # where the file ends inside a record


def _walk(path: Path, data: bytes, summary: Any) -> Recording:
    """Every record from the start, each chunk on its own; damaged ones skipped."""
    rec = _empty(path)
    rec.complete = summary is not None
    w = _Walk()
    if summary is not None:  # the summary knows every schema and channel, also those of a lost chunk
        w.schemas.update(summary.schemas)
        w.channels.update(summary.channels)
    starts = sorted(c.chunk_start_offset for c in summary.chunk_indexes) if summary is not None else []
    end = _data_end(data, summary)
    pos = len(MAGIC)
    while pos < end:
        if end - pos < 9:
            w.cut = f"after byte {pos}"
            break
        opcode, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        body_end = pos + 9 + length
        if opcode not in _DATA_OPCODES or body_end > end:
            nxt = _next_chunk(data, pos + 1, end, starts)
            if body_end > end and opcode in _DATA_OPCODES and nxt is None:
                w.cut = f"after byte {pos}"  # the last record is incomplete: a cut, not damage
                break
            w.bad.append(f"bytes {pos}-{nxt if nxt is not None else end}: not a record")
            if nxt is None:
                break
            pos = nxt
            continue
        if opcode in (Opcode.DATA_END, Opcode.FOOTER):
            break
        _record(rec, w, opcode, data[pos + 9 : body_end], pos)
        pos = body_end
    return _recording(path, rec, w)


def _data_end(data: bytes, summary: Any) -> int:
    """Where the data section ends: at the summary (its offset in the footer), else the file's end."""
    if summary is not None and len(data) >= 8 + 29:
        footer = data[-8 - 29 :]
        if footer[0] == Opcode.FOOTER:
            start = int.from_bytes(footer[9:17], "little")
            if len(MAGIC) < start <= len(data):
                return start
    return len(data)


def _next_chunk(data: bytes, after: int, end: int, starts: list[int]) -> int | None:
    """The next chunk's offset: from the summary's index, else the next bytes that read as a chunk."""
    if starts:
        return next((s for s in starts if s >= after), None)
    k = data.find(bytes([Opcode.CHUNK]), after, end)
    while k >= 0:
        if _reads_as_chunk(data, k, end):
            return k
        k = data.find(bytes([Opcode.CHUNK]), k + 1, end)
    return None


def _reads_as_chunk(data: bytes, k: int, end: int) -> bool:
    length = int.from_bytes(data[k + 1 : k + 9], "little")
    if length < 36 or k + 9 + length > end:
        return False
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[k + 9 : k + 9 + length])))
    except Exception:
        return False
    return chunk.compression in _COMPRESSIONS and chunk.uncompressed_size < 1 << 32


def _record(rec: Recording, w: _Walk, opcode: int, body: bytes, pos: int) -> None:
    """One record of the data section; a chunk that does not read whole is counted, not read."""
    stream = ReadDataStream(io.BytesIO(body))
    try:
        if opcode == Opcode.CHUNK:
            w.chunks += 1
            chunk = Chunk.read(stream)
            inner = breakup_chunk(chunk, validate_crc=True)  # all of it, or none of it
        elif opcode == Opcode.SCHEMA:
            inner = [Schema.read(stream)]
        elif opcode == Opcode.CHANNEL:
            inner = [Channel.read(stream)]
        elif opcode == Opcode.MESSAGE:
            inner = [Message.read(stream, len(body))]
        elif opcode == Opcode.METADATA:
            inner = [Metadata.read(stream)]
        else:
            return  # indexes, attachments: nothing a reader of Opportune's recordings needs
    except Exception as exc:  # zstd, CRC, a record that does not parse
        what = "chunk" if opcode == Opcode.CHUNK else "record"
        w.bad.append(f"the {what} at byte {pos} ({type(exc).__name__}: {str(exc)[:120] or 'damaged'})")
        return
    for record in inner:
        if isinstance(record, Schema):
            w.schemas[record.id] = record
        elif isinstance(record, Channel):
            w.channels[record.id] = record
        elif isinstance(record, Metadata):
            rec.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Message):
            channel = w.channels.get(record.channel_id)
            if channel is None:
                w.orphans += 1
                continue
            rec.messages.append(_message(w.schemas.get(channel.schema_id), channel, record))


def _recording(path: Path, rec: Recording, w: _Walk) -> Recording:
    for schema in w.schemas.values():
        try:
            rec.schemas[schema.name] = json.loads(schema.data) if schema.data else {}
        except ValueError:
            rec.schemas[schema.name] = {}
    for channel in w.channels.values():
        s = w.schemas.get(channel.schema_id)
        rec.channels[channel.topic] = s.name if s else None
        rec.encodings[channel.topic] = channel.message_encoding
    rec.damaged_chunks = len(w.bad)
    said = []
    if w.bad:
        said.append(
            f"{len(w.bad)} damaged part(s) skipped ({'; '.join(w.bad[:3])}{'; ...' if len(w.bad) > 3 else ''}), "
            f"{w.chunks} chunks seen"
        )
    if w.orphans:
        said.append(f"{w.orphans} messages of channels whose record was lost skipped")
    if not rec.complete:
        said.append(
            f"the recording is cut {w.cut or 'at its end'} (not closed cleanly, no summary): "
            "read up to its last complete chunk"
        )
    rec.problem = "; ".join(said)
    if said:
        rec.problem += f"; read {len(rec.messages)} messages"
    if not rec.messages and not rec.metadata:
        raise _error(path, "damaged_recording", rec.problem or "no records")
    rec.messages.sort(key=lambda m: m.log_time_ns)
    return rec


def _empty(path: Path) -> Recording:
    return Recording(path=path, messages=[], metadata={}, schemas={}, channels={}, files=[path])


def _message(schema: Schema | None, channel: Channel, message: Message) -> Recorded:
    return Recorded(
        topic=channel.topic,
        schema=schema.name if schema else None,
        log_time_ns=message.log_time,
        publish_time_ns=message.publish_time,
        data=bytes(message.data),
    )
