"""A debug hook: a peer's Python memory, written down as it runs, to find what grows.

``OPPORTUNE_TRACEMALLOC=<folder>[,<every_s>]`` in a peer's environment (the
launcher passes its own on) starts :mod:`tracemalloc` before the peer builds
anything and writes, every ``every_s`` wall seconds (60 by default), a snapshot
``<folder>/<peer>-<pid>-<n>.tracemalloc`` and the count of live objects by type
``<peer>-<pid>-<n>.types.json``.  Two snapshots of one process are compared
with ``tracemalloc.Snapshot.load(a).compare_to(Snapshot.load(b), "lineno")``.
Off unless the variable is set: tracing slows a peer and takes memory of its own.
"""

from __future__ import annotations

import collections
import gc
import json
import logging
import os
import threading
import tracemalloc
from pathlib import Path

log = logging.getLogger("opportune.memory")

VARIABLE = "OPPORTUNE_TRACEMALLOC"


def parse(value: str) -> tuple[Path, float]:
    """``<folder>[,<every_s>]`` -> (folder, seconds); a clear error for anything else."""
    folder, _, every = value.partition(",")
    try:
        seconds = float(every) if every else 60.0
    except ValueError:
        raise ValueError(f"{VARIABLE}={value!r}: the period after the comma is not a number of seconds") from None
    if not folder or seconds <= 0:
        raise ValueError(f"{VARIABLE}={value!r}: give <folder>[,<seconds> > 0]")
    return Path(folder), seconds


def start_if_asked(name: str) -> threading.Event | None:
    """Start tracing and the writer thread if the variable says so; the event stops it."""
    value = os.environ.get(VARIABLE, "")
    if not value:
        return None
    folder, every = parse(value)
    folder.mkdir(parents=True, exist_ok=True)
    tracemalloc.start(8)
    stop = threading.Event()
    stem = f"{name.replace('/', '_')}-{os.getpid()}"

    def write() -> None:
        n = 0
        while not stop.wait(every):
            n += 1
            tracemalloc.take_snapshot().dump(str(folder / f"{stem}-{n}.tracemalloc"))
            types = collections.Counter(type(o).__qualname__ for o in gc.get_objects())
            (folder / f"{stem}-{n}.types.json").write_text(json.dumps(dict(types.most_common(60))), encoding="utf-8")

    threading.Thread(target=write, name="tracemalloc", daemon=True).start()
    log.info("tracing memory into %s every %g s (%s)", folder, every, VARIABLE)
    return stop
