"""``opportune inspect``: what a recording holds.

Its file, deployment and version; its duration in wall and mission time;
every channel with its schema and message count; and every task with how it
ended, from the last status the user layer published for it.
"""

from __future__ import annotations

import collections
from collections.abc import Callable

from opportune.components.recorder.channels import is_liveliness
from opportune.components.runtime.clock import format_mission as hms
from opportune.components.runtime.timeofday import annotate, day_from_metadata
from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.status import TaskStatus

from .reading import Recording


def task_outcomes(recording: Recording) -> dict[str, TaskStatus]:
    """The last status of each task."""
    last: dict[str, TaskStatus] = {}
    for m in recording.messages:
        if "/data/status/" in m.topic:
            try:
                s = decode(m.data, TaskStatus)
            except DecodeError:
                continue
            last[s.task_id] = s
    return last


def summary_record(recording: Recording) -> dict[str, object]:
    """What the recording is, as data (the first line of ``inspect --json``)."""
    meta = recording.metadata.get("opportune", {})
    stats = recording.metadata.get("recording", {})
    record: dict[str, object] = {
        "kind": "recording",
        "path": str(recording.path),
        "files": len(recording.files),  # a split recording's several (components/recorder/bounds.py)
        "messages": len(recording.messages),
        "channels": len(recording.channels),
        "complete": recording.complete,
        "problem": recording.problem,
        "deployment": meta.get("deployment"),
        "robot": meta.get("robot"),
        "opportune_version": meta.get("opportune_version"),
        "started_utc": meta.get("started_utc"),
        "received": stats.get("received"),
        "written": stats.get("written"),
        "failed": stats.get("failed"),
        "dropped": stats.get("dropped"),
    }
    if recording.messages:
        first, end = recording.messages[0].log_time_ns, recording.messages[-1].log_time_ns
        record["wall_s"] = round((end - first) / 1e9, 3)
        if recording.clock() is not None:
            record["mission_start_s"] = round(recording.mission_s(first), 3)
            record["mission_end_s"] = round(recording.mission_s(end), 3)
            record["speed"] = (recording.clock() or (0, 1))[1]
    day = day_from_metadata(recording.metadata.get("clock", {}))
    if day is not None:
        record["timezone"], record["mission_zero"] = day.timezone, day.at(0).isoformat()
    return record


def records(recording: Recording) -> list[dict[str, object]]:
    """``inspect --json``: the recording, then each channel, then each task as it ended."""
    counts = collections.Counter(m.topic for m in recording.messages)
    out = [summary_record(recording)]
    for topic in sorted(recording.channels, key=lambda t: (is_liveliness(t), t)):
        out.append(
            {
                "kind": "channel",
                "topic": topic,
                "messages": counts.get(topic, 0),
                "schema": recording.channels[topic],
            }
        )
    for task_id, s in sorted(task_outcomes(recording).items(), key=lambda kv: kv[1].t_s):
        out.append({"kind": "task", "task_id": task_id, "state": s.state, "t_s": s.t_s, "reason": s.reason})
    return out


def describe(recording: Recording, out: Callable[[str], None] = print) -> None:
    meta = recording.metadata.get("opportune", {})
    day = day_from_metadata(recording.metadata.get("clock", {}))
    several = f" (and {len(recording.files) - 1} more files: {recording.files[-1].name} the last)" if len(recording.files) > 1 else ""
    out(f"{recording.path}{several}: {len(recording.messages)} messages on {len(recording.channels)} channels")
    if recording.problem:
        out(f"  warning: {recording.problem}")
    out(
        f"  deployment {meta.get('deployment', '?')}, robot {meta.get('robot', '?')}, opportune {meta.get('opportune_version', '?')}"
    )
    out(
        f"  recorded {meta.get('keys', '?')} and liveliness {meta.get('liveliness', '?')}, from {meta.get('started_utc', '?')}"
    )
    if recording.messages:
        first, end = recording.messages[0].log_time_ns, recording.messages[-1].log_time_ns
        line = f"  duration {(end - first) / 1e9:.1f} s of wall time"
        if recording.clock() is not None:
            _, speed = recording.clock() or (0, 1)
            a, b = recording.mission_s(first), recording.mission_s(end)
            line += f", mission {hms(a)} to {hms(b)} (clock x{speed:g})"
            if day is not None:
                line += f"; {day.clock(a)} to {day.clock(b)} {day.timezone}"
        out(line)
    stats = recording.metadata.get("recording")
    if stats:
        out(
            f"  the recorder received {stats.get('received')} and wrote {stats.get('written')} ({stats.get('failed')} failed"
            + (f", {stats['dropped']} not written for want of space" if stats.get("dropped", "0") != "0" else "")
            + ")"
        )
    counts = collections.Counter(m.topic for m in recording.messages)
    width = max((len(t) for t in recording.channels), default=10)
    out("")
    out(f"  {'channel':<{width}}  {'messages':>8}  schema")
    for topic in sorted(recording.channels, key=lambda t: (is_liveliness(t), t)):
        out(f"  {topic:<{width}}  {counts.get(topic, 0):>8}  {recording.channels[topic] or '(none)'}")
    outcomes = task_outcomes(recording)
    if outcomes:
        out("")
        out("  tasks, as they ended:")
        for task_id, s in sorted(outcomes.items(), key=lambda kv: kv[1].t_s):
            reason = f"  ({annotate(s.reason, day)})" if s.reason else ""
            when = f"{hms(s.t_s):>7}" + (f" ({day.clock(s.t_s)})" if day is not None else "")
            out(f"    {task_id:<22} {s.state:<9} at {when}{reason}")
