"""The shipped Foxglove layout (deploy/foxglove/opportune.json) read as data, and its check.

The check itself is tested here on recordings made by hand; the demo's own
recording is checked against the layout by the README block's test
(tests/integration/test_readme.py: ``opportune foxglove --check demo`` after the demo)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import msgspec

from opportune.components.foxglove.layout import (
    Need,
    for_robot,
    needs,
    placed,
    problems,
    recording_robot,
    split_path,
)
from opportune.components.replay.reading import Recorded, Recording
from tests.conftest import ROOT

LAYOUT = json.loads((ROOT / "deploy" / "foxglove" / "opportune.json").read_text())


STATE = "opportune/demo/data/state"


def _recording(*messages: tuple[str, str | None, Any]) -> Recording:
    recorded = [Recorded(topic=t, schema=s, log_time_ns=k, publish_time_ns=k, data=msgspec.json.encode(doc))
                for k, (t, s, doc) in enumerate(messages)]  # fmt: skip
    return Recording(path=Path("test.mcap"), messages=recorded, metadata={}, schemas={},
                     channels={m.topic: m.schema for m in recorded})  # fmt: skip


def _entity(frame: str = "building") -> dict[str, Any]:
    return {"entities": [{"frame_id": frame, "id": "robot/demo"}], "deletions": []}


# what each of the layout's panels reads, as a recording of the demo would hold it
COMPLETE = [
    ("foxglove/map", "foxglove.SceneUpdate", _entity()),
    ("foxglove/scene", "foxglove.SceneUpdate", _entity()),
    ("foxglove/log", "foxglove.Log", {"message": "t1 done", "level": 2}),
    (STATE, "opportune.RobotState", {"location": "Home", "running": None}),
    (STATE, "opportune.RobotState", {"location": "Kitchen", "running": {"subtask_id": "t1.visit", "progress": 0.5}}),
    ("opportune/demo/data/schedule", "opportune.Schedule", {"objective": 12}),
    ("opportune/demo/data/decisions", "opportune.Decision", {"action": "reschedule"}),
]


def test_the_shipped_layout_places_every_panel_it_configures_and_each_is_one_this_check_knows() -> None:
    wanted, wrong = needs(LAYOUT)
    assert wrong == []
    assert sorted(placed(LAYOUT["layout"])) == sorted(LAYOUT["configById"])
    by_panel = {(n.panel, n.topic, n.fields) for n in wanted}
    assert ("3D!opportune", "foxglove/scene", ()) in by_panel and ("Log!opportune", "foxglove/log", ()) in by_panel
    assert ("Plot!progress", STATE, ("running", "progress")) in by_panel
    assert Need("3D!opportune", "foxglove/map", "foxglove.SceneUpdate") in wanted


def test_the_layout_made_for_another_robot_reads_that_robots_recording() -> None:
    # the shipped layout names the robot "demo": another robot's recording opens empty in it
    other = [(t.replace("opportune/demo/", "opportune/r7/"), s, d) for t, s, d in COMPLETE]
    recording = _recording(*other)
    assert recording_robot(recording) == "r7"
    assert len(problems(LAYOUT, recording)) == 5  # two state transitions, progress, objective, decisions
    assert problems(for_robot(LAYOUT, "r7"), recording) == []
    assert for_robot(LAYOUT, "demo") == LAYOUT and LAYOUT["configById"] != for_robot(LAYOUT, "r7")["configById"]


def test_a_message_path_is_a_topic_and_its_fields() -> None:
    assert split_path("opportune/demo/data/state.running.progress") == (STATE, ("running", "progress"))
    assert split_path("foxglove/scene.entities[:].id") == ("foxglove/scene", ("entities", "id"))
    assert split_path('"a.b/c".x') == ("a.b/c", ("x",))
    assert split_path("opportune/demo/data/decisions") == ("opportune/demo/data/decisions", ())


def test_a_recording_with_what_every_panel_reads_passes() -> None:
    assert problems(LAYOUT, _recording(*COMPLETE)) == []


def test_each_way_a_panel_would_open_empty_is_named() -> None:
    without_log = [m for m in COMPLETE if m[0] != "foxglove/log"]
    assert problems(LAYOUT, _recording(*without_log)) == ["Log!opportune: foxglove/log: no such topic in the recording"]
    wrong_schema = [(t, "opportune.Event" if t == "foxglove/log" else s, d) for t, s, d in COMPLETE]
    assert problems(LAYOUT, _recording(*wrong_schema)) == [
        "Log!opportune: foxglove/log: schema opportune.Event, the panel draws foxglove.Log"
    ]
    idle = [m for m in COMPLETE if not (m[0] == STATE and m[2]["running"])]  # never a running subtask
    assert problems(LAYOUT, _recording(*idle)) == [
        f"StateTransitions!opportune: {STATE}.running.subtask_id: no message has a value there",
        f"Plot!progress: {STATE}.running.progress: no message has a number there",
    ]
    elsewhere = [(t, s, _entity("map") if t == "foxglove/scene" else d) for t, s, d in COMPLETE]
    assert problems(LAYOUT, _recording(*elsewhere)) == [
        "3D!opportune: follows frame 'building', the entities are in ['building', 'map']"
    ]


def test_a_layout_with_a_panel_not_placed_or_unknown_is_wrong_in_itself() -> None:
    layout = json.loads(json.dumps(LAYOUT))
    layout["configById"]["Gauge!x"] = {}
    layout["configById"]["Log!spare"] = {"topicToRender": "foxglove/log"}
    _, wrong = needs(layout)
    assert wrong == [
        "Gauge!x: configured but not placed in the layout",
        "Gauge!x: a Gauge panel, which this check does not know",
        "Log!spare: configured but not placed in the layout",
    ]
