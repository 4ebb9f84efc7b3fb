"""Every wire type by its schema name, and its JSON Schema for MCAP and Foxglove.

The schema name (``opportune.Schedule``) is what recordings carry as the MCAP
schema name and what a Zenoh sample's encoding names.
"""

from __future__ import annotations

from typing import Any

import msgspec

from .clock import ClockStart
from .commands import SubtaskCommand
from .common import Error
from .decisions import Decision
from .events import Event
from .fleet import Assignment
from .map import Map
from .navigation import NavCommand, Pose
from .pool import TaskPool
from .requests import TaskLayerReply, TaskLayerRequest, UserReply, UserRequest
from .schedule import Schedule
from .solve import SolveReply, SolveRequest
from .state import RobotState
from .status import TaskStatus
from .task import Subtask, Task, TaskRequest
from .world import WorldChange

TYPES: dict[str, Any] = {
    "opportune.Map": Map,
    "opportune.TaskRequest": TaskRequest,
    "opportune.Task": Task,
    "opportune.Subtask": Subtask,
    "opportune.RobotState": RobotState,
    "opportune.Event": Event,
    "opportune.Decision": Decision,
    "opportune.Schedule": Schedule,
    "opportune.SolveRequest": SolveRequest,
    "opportune.SolveReply": SolveReply,
    "opportune.TaskStatus": TaskStatus,
    "opportune.SubtaskCommand": SubtaskCommand,
    "opportune.UserRequest": UserRequest,
    "opportune.UserReply": UserReply,
    "opportune.Error": Error,
    "opportune.TaskPool": TaskPool,
    "opportune.TaskLayerRequest": TaskLayerRequest,
    "opportune.TaskLayerReply": TaskLayerReply,
    "opportune.WorldChange": WorldChange,
    "opportune.NavCommand": NavCommand,
    "opportune.Pose": Pose,
    "opportune.Assignment": Assignment,
    "opportune.ClockStart": ClockStart,
}


def json_schema(name: str) -> dict[str, Any]:
    """The JSON Schema of ``name`` with an object at the top.

    msgspec puts a ``$ref`` (or, for a union, an ``anyOf``) at the top; MCAP
    viewers such as Foxglove want ``"type": "object"`` there, so the root
    definition is lifted out of ``$defs`` and the rest of ``$defs`` kept in it.
    """
    raw = msgspec.json.schema(TYPES[name])
    defs: dict[str, Any] = dict(raw.get("$defs", {}))
    if "$ref" in raw:
        root_name = raw["$ref"].rsplit("/", 1)[-1]
        root = dict(defs.pop(root_name))
        if defs:
            # references inside still point at #/$defs/..., which stays valid
            root["$defs"] = {**defs, root_name: dict(root)}
    else:
        root = {"type": "object", "anyOf": raw["anyOf"], "$defs": defs}
    root["title"] = name
    root["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return root
