"""The recorder as a Zenoh peer: every message of the namespace to MCAP.

Subscribes to ``opportune/<robot>/**`` (or the configured key expressions) and
to the liveliness tokens ``opportune/<robot>/alive/*``; writes
``recordings/<deployment>-<robot>-<UTC time>.mcap``.  Callbacks only hand the
sample to :class:`~.writer.ThreadedWriter`; its thread writes.  On SIGTERM or
SIGINT the runtime stops the loop, the subscribers are undeclared, the queue is
drained and the file finished (index and summary), before the session closes.

Queries and replies (``srv/``) cannot be subscribed to, so they are not in a
recording; the task layer publishes each solve request and reply on
``data/solve/request`` and ``data/solve/reply`` so that the decisions are.

Every payload is checked against its schema before it is written
(``channels.py``); one that does not fit is recorded as a ``Refused`` on
``data/refused``.  A sample whose schema is a layer's own (named in its
encoding, in no table the recorder has) is held while the recorder asks the
layer for it on ``schema/<name>`` (docs/layers.md), at most ``hold_s``.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any

import msgspec

from opportune.components import __version__
from opportune.components.errors import InputError
from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.components.runtime.timeofday import mission_day
from opportune.components.runtime.wire import Asker, Outlet
from opportune.schemas import topics
from opportune.schemas.codec import encode
from opportune.schemas.common import Error
from opportune.schemas.events import Failure, Opportunity
from opportune.schemas.keys import Keys
from opportune.schemas.records import GetSchema, TopicSchema

from .bounds import Limits
from .channels import Channels
from .rotation import Change, Rotation
from .writer import CHUNK_BYTES, FLUSH_S, ThreadedWriter

log = logging.getLogger("opportune.recorder")

SPACE_PARAMETER = "recording_space"  # the parameter of the recorder's stop (a failure) and start again


class RecorderConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    keys: list[str] = []  # key expressions to record; default opportune/<robot>/**
    alive: list[str] = []  # liveliness key expressions; default opportune/<robot>/alive/*
    folder: str = "recordings"
    file: str = ""  # an explicit path instead of <folder>/<deployment>-<robot>-<time>.mcap
    deployment: str = ""  # the deployment file, named in the metadata and the file name
    chunk_bytes: Annotated[int, msgspec.Meta(ge=1024, le=64 * 1024 * 1024)] = CHUNK_BYTES
    flush_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = FLUSH_S
    # the building Foxglove's 3D panel draws (foxglove/scene); "" records no Foxglove channels
    map: str = "office"
    # how long samples wait for the schema a layer brings before they are refused (no_schema)
    hold_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 5.0
    # split, retention, free-space floor, compression (bounds.py; a deployment's [recording] table)
    limits: Limits = Limits()


def recording_path(config: RecorderConfig, now: datetime) -> Path:
    if config.file:
        return Path(config.file)
    stem = Path(config.deployment).stem if config.deployment else "deployment"
    path = Path(config.folder) / f"{stem}-{config.robot}-{now:%Y%m%d-%H%M%S}.mcap"
    # A recorder restarted within the same second must not write over the file
    # its previous run left: the next free name instead.
    k = 1
    while path.exists():
        path = Path(config.folder) / f"{stem}-{config.robot}-{now:%Y%m%d-%H%M%S}-{k}.mcap"
        k += 1
    return path


class RecorderPeer:
    def __init__(self, rt: Runtime, config: RecorderConfig) -> None:
        self.rt = rt
        started = datetime.now(UTC)
        keys = config.keys or [f"{rt.keys.base}/**"]
        alive = config.alive or [rt.keys.alive()]
        self.path = recording_path(config, started)
        metadata = {
            "deployment": config.deployment,
            "robot": config.robot,
            "opportune_version": __version__,
            "keys": " ".join(keys),
            "liveliness": " ".join(alive),
            "started_utc": started.isoformat(),
            "speed": repr(config.speed),
        }
        self.hold_s = config.hold_s
        self.askers: list[Asker[TopicSchema]] = []
        self.events = Outlet(rt.session, f"{rt.keys.base}/{topics.EVENTS.pattern}", topics.EVENTS)
        try:
            self.files = Rotation(
                self.path, metadata, config.limits, chunk_bytes=config.chunk_bytes, say=self._say
            )
        except OSError as exc:  # its folder cannot be made (a path under a file, no permission)
            why = "a file is there, not a folder" if isinstance(exc, FileExistsError) else exc.strerror or str(exc)
            raise InputError(
                Error(code="storage_unavailable", where=str(self.path),
                      detail=f"cannot record there: {exc.filename or self.path.parent}: {why}")
            ) from None  # fmt: skip
        self.writer = ThreadedWriter(
            self.files,
            flush_s=config.flush_s,
            foxglove=_foxglove(config.map),
            channels=Channels(config.robot),
            ask=self._ask_schema,
        )
        s = rt.session
        self.entities: list[Any] = [s.declare_subscriber(k, self.writer.on_sample) for k in keys]
        self.entities += [
            s.liveliness().declare_subscriber(k, self.writer.on_liveliness, history=True) for k in alive
        ]
        rt.reads += keys + alive
        self.clock_written = False
        self.wall0 = time.monotonic()
        log.info("recording %s to %s", ", ".join(keys + alive), self.path)

    def _say(self, kind: Change, text: str) -> None:
        """What the files did (from the writer thread): a stop or start of the recording
        is said once in the log and on data/events; a split or a deletion in the log."""
        if kind in ("split", "deleted"):
            log.info("%s", text)
            return
        log.warning("%s", text)
        t_s = self.rt.now_s()
        event = (Failure if kind == "stop" else Opportunity)(parameter=SPACE_PARAMETER, t_s=t_s, detail=text[:4000])
        try:
            self.events.put(event)
        except Exception as exc:  # a closing session: the log has said it
            log.debug("could not publish %s: %s", kind, exc)

    def _ask_schema(self, robot: str, name: str) -> None:
        """Ask the layer that brings ``name`` for its schema (from the writer thread; never waits)."""
        asker: Asker[TopicSchema] = Asker(self.rt.session, Keys(robot).schema(name), topics.SCHEMA_SERVICE)
        self.askers.append(asker)

        def told(answer: object) -> None:
            if isinstance(answer, TopicSchema):
                self.writer.told(encode(answer))
            else:
                log.warning("no schema for %s: %s", name, answer)
                self.writer.not_told(name)

        asker.ask_then(GetSchema(), self.hold_s, told)

    def handle(self, handler: Callable[[Any], None], item: Any) -> None:
        pass  # callbacks go straight to the writer's queue, not through the main loop

    def tick(self) -> None:
        if not self.clock_written and self.rt.clock is not None:
            # The mission clock of this run: replay --replace and plot map recorded
            # wall times to mission times with it.
            self.clock_written = True
            clock = self.rt.clock
            day = mission_day(clock.epoch, clock.speed, self.rt.config.timezone, self.rt.config.mission_start)
            self.writer.metadata(
                "clock",  # with the building's time of day (runtime/timeofday.py), for plots
                {
                    "epoch": repr(clock.epoch),
                    "speed": repr(clock.speed),
                    "timezone": day.timezone,
                    "origin": repr(day.origin),
                },
            )

    def close(self) -> None:
        for entity in self.entities:
            entity.undeclare()
        self.entities = []

        def last(file: Rotation) -> None:
            file.metadata(
                "recording",
                {
                    "received": str(self.writer.received),
                    "written": str(file.messages),
                    "refused": str(self.writer.channels.refused),
                    "failed": str(self.writer.failed),
                    "dropped": str(file.dropped),
                    "files": str(len(file.files)),
                    "stopped_utc": datetime.now(UTC).isoformat(),
                },
            )

        self.writer.close(then=last)
        for asker in self.askers:
            asker.close()
        self.events.close()
        log.info(
            "recorded %d messages (%d failed, %d not written for want of space) to %s in %d file(s) in %.1f s",
            self.writer.written,
            self.writer.failed,
            self.files.dropped,
            self.path,
            len(self.files.files),
            time.monotonic() - self.wall0,
        )


def _foxglove(map_name: str) -> Any:
    """The Foxglove channels' view of the building, or None (no map named, or none found)."""
    if not map_name:
        return None
    from opportune.components.domain.building import find_map
    from opportune.components.domain.layout import layout
    from opportune.components.errors import InputError

    from .foxglove_scene import FoxgloveView

    try:
        return FoxgloveView(layout(find_map(map_name)))
    except InputError as exc:
        log.warning("no Foxglove scene: %s", exc)
        return FoxgloveView(None)


def main(argv: list[str] | None = None) -> int:
    return serve(argv, RecorderConfig, "recorder", RecorderPeer)


if __name__ == "__main__":
    sys.exit(main())
