"""Pure: what a Foxglove layout file asks of a recording, and whether a recording has it.

A layout (``deploy/foxglove/opportune.json``, the file Foxglove's "Import
from file..." reads) names, panel by panel, the topics it shows and, for
plots and state transitions, message paths into them
(``opportune/demo/data/state.running.progress``).  A panel that names a topic
the recording lacks, or a path no message has, opens empty; Foxglove does not
say why.  This reads the layout as data and checks each need against a
recording read by the official reader: the topic is there, with the schema
the panel draws (the 3D panel a ``foxglove.SceneUpdate``, the Log panel a
``foxglove.Log``), the 3D panel follows the frame the entities are in, and
every message path reaches a value (a number, for a plot) in at least one
message.  It cannot say how Foxglove will render them: only that every panel
has what it reads.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from opportune.components.replay.reading import Recording
from opportune.schemas.keys import Keys

# The robot the shipped layout's topics name (``opportune/demo/...``): a layout for another
# robot is the same file with its namespace (``for_robot``).
LAYOUT_ROBOT = "demo"


def for_robot(layout: Any, robot: str, named: str = LAYOUT_ROBOT) -> Any:
    """``layout`` with every topic of robot ``named`` moved to ``robot``'s namespace."""
    old, new = f"{Keys(named).base}/", f"{Keys(robot).base}/"
    if isinstance(layout, dict):
        return {k: for_robot(v, robot, named) for k, v in layout.items()}
    if isinstance(layout, list):
        return [for_robot(v, robot, named) for v in layout]
    if isinstance(layout, str) and layout.startswith(old):
        return new + layout[len(old):]
    return layout


def recording_robot(recording: Recording) -> str | None:
    """The robot whose topics a recording holds most of (``opportune/<robot>/data/...``)."""
    counts: dict[str, int] = {}
    for topic in recording.channels:
        parts = topic.split("/")
        if len(parts) > 2 and parts[0] == "opportune" and parts[2] == "data":
            counts[parts[1]] = counts.get(parts[1], 0) + 1
    return max(counts, key=lambda r: counts[r]) if counts else None


# The panels this checks, by the prefix of their id ("3D!abc"), and the schema each needs on its topics.
SCHEMAS: dict[str, str | None] = {
    "3D": "foxglove.SceneUpdate",
    "Log": "foxglove.Log",
    "Plot": None,
    "StateTransitions": None,
    "RawMessages": None,
}


@dataclass(frozen=True)
class Need:
    """One thing a panel reads: a topic, the schema it draws, the fields of a message path."""

    panel: str  # the panel's id in the layout
    topic: str
    schema: str | None = None  # None: any schema
    fields: tuple[str, ...] = ()  # after the topic: ("running", "progress")
    number: bool = False  # a plot: the value must be a number


def split_path(path: str) -> tuple[str, tuple[str, ...]]:
    """A message path as (topic, fields): ``a/b/state.running.progress`` -> (``a/b/state``, (running, progress)).

    Topic names here have no dots; a quoted topic (``"a.b".x``) is taken whole."""
    m = re.match(r'^"([^"]+)"(.*)$', path)
    topic, rest = (m.group(1), m.group(2)) if m else (path.split(".", 1)[0], path[len(path.split(".", 1)[0]) :])
    fields = tuple(f for f in re.sub(r"\[[^\]]*\]", "", rest).split(".") if f)
    return topic, fields


def placed(node: Any) -> Iterator[str]:
    """The panel ids the layout tree places (a leaf is an id, a split has first and second)."""
    if isinstance(node, str):
        yield node
    elif isinstance(node, dict):
        for side in ("first", "second"):
            if side in node:
                yield from placed(node[side])


def needs(layout: dict[str, Any]) -> tuple[list[Need], list[str]]:
    """Every panel's needs, and what is wrong with the layout itself (a panel not placed, one unknown)."""
    configs: dict[str, Any] = layout.get("configById", {})
    found: list[Need] = []
    wrong: list[str] = []
    ids = list(placed(layout.get("layout")))
    for pid in ids:
        if pid not in configs:
            wrong.append(f"{pid}: placed in the layout but has no config")
    for pid, config in configs.items():
        kind = pid.split("!", 1)[0]
        if pid not in ids:
            wrong.append(f"{pid}: configured but not placed in the layout")
        if kind not in SCHEMAS:
            wrong.append(f"{pid}: a {kind} panel, which this check does not know")
            continue
        schema = SCHEMAS[kind]
        if kind == "3D":
            found += [Need(pid, t, schema) for t, s in config.get("topics", {}).items() if s.get("visible", True)]
        elif kind == "Log":
            found.append(Need(pid, config.get("topicToRender", ""), schema))
        elif kind == "RawMessages":
            topic, fields = split_path(config.get("topicPath", ""))
            found.append(Need(pid, topic, None, fields))
        else:
            for series in config.get("paths", []):
                topic, fields = split_path(series.get("value", ""))
                found.append(Need(pid, topic, None, fields, number=kind == "Plot"))
    return found, wrong


def value_at(doc: Any, fields: tuple[str, ...]) -> Any:
    for f in fields:
        if not isinstance(doc, dict) or f not in doc:
            return None
        doc = doc[f]
    return doc


def _fits(value: Any, number: bool) -> bool:
    """A value a plot (a number) or a state transition (a number, a string, a truth value) can show."""
    if isinstance(value, bool):
        return not number
    return isinstance(value, int | float) or (not number and isinstance(value, str))


def problems(layout: dict[str, Any], recording: Recording) -> list[str]:
    """What a panel of ``layout`` would miss in ``recording``; [] when every panel has what it reads."""
    wanted, out = needs(layout)
    by_topic: dict[str, list[Any]] = {}
    for m in recording.messages:
        if m.topic in {n.topic for n in wanted}:
            by_topic.setdefault(m.topic, []).append(m.json())
    for need in wanted:
        where = f"{need.panel}: {need.topic}"
        if need.topic not in recording.channels:
            out.append(f"{where}: no such topic in the recording")
            continue
        schema = recording.channels[need.topic]
        if need.schema is not None and schema != need.schema:
            out.append(f"{where}: schema {schema}, the panel draws {need.schema}")
        messages = by_topic.get(need.topic, [])
        if not messages:
            out.append(f"{where}: no message")
            continue
        if need.fields and not any(_fits(value_at(doc, need.fields), need.number) for doc in messages):
            path = ".".join(need.fields)
            out.append(f"{where}.{path}: no message has {'a number' if need.number else 'a value'} there")
    out += _frames(layout, recording)
    return out


def _frames(layout: dict[str, Any], recording: Recording) -> list[str]:
    """A 3D panel that follows a frame: the entities of its topics are in that frame."""
    out = []
    for pid, config in layout.get("configById", {}).items():
        frame = config.get("followTf") if pid.startswith("3D!") else None
        if not frame:
            continue
        topics = {t for t, s in config.get("topics", {}).items() if s.get("visible", True)}
        frames = {e.get("frame_id") for m in recording.messages if m.topic in topics
                  for e in m.json().get("entities", [])}  # fmt: skip
        if frames and frames != {frame}:
            out.append(f"{pid}: follows frame {frame!r}, the entities are in {sorted(map(str, frames))}")
    return out


def shows(layout: dict[str, Any], recording: Recording) -> list[str]:
    """Which panel shows what of ``recording``: one line a need, with its message count."""
    wanted, _ = needs(layout)
    counts: dict[str, int] = {}
    for m in recording.messages:
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return [
        f"{n.panel:<28} {n.topic}{'.' + '.'.join(n.fields) if n.fields else ''}"
        f" ({counts.get(n.topic, 0)} messages{', ' + str(recording.channels.get(n.topic)) if n.topic in recording.channels else ''})"
        for n in wanted
    ]
