"""A valid example of every wire type a peer listens for, and seeded ways to break it.

``broken(doc, rng)`` breaks a decoded JSON document in one place: a value of
the wrong type, a huge or negative number, a huge string, an unknown enum or
tag value, a field removed, an unknown field added, a window reversed.  It
works on plain JSON values with a :class:`random.Random`, so the property
tests (through hypothesis's ``randoms()``) and ``opportune bench fuzz`` share
it without the bench needing a test library.  ``garbage(rng)`` makes payloads
that are not JSON at all, or JSON nested too deep.
"""

from __future__ import annotations

import copy
import random
from typing import Any

from opportune.components.domain.building import find_map
from opportune.schemas.clock import ClockStart, GetClock
from opportune.schemas.commands import InterruptSubtask, StartSubtask, SubtaskCommand
from opportune.schemas.common import Error
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Failure, Opportunity
from opportune.schemas.fleet import Assignment, RobotQuote
from opportune.schemas.logs import LogLine
from opportune.schemas.navigation import NavGoal, NavStop, Pose
from opportune.schemas.operations import OperationResult, StartOperation, StopOperation
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.records import GetHeard, GetSchema, Heard, Liveliness, Refused, TopicSchema
from opportune.schemas.requests import (
    Accepted,
    AddTask,
    Cancel,
    GetHistory,
    GetQuote,
    GetSnapshot,
    History,
    Quote,
    Rejected,
    Submit,
    TaskLayerReply,
    TaskLayerRequest,
    UserReply,
    UserRequest,
)
from opportune.schemas.ros2 import (
    Ros2Call,
    Ros2CallReply,
    Ros2Cancel,
    Ros2CancelReply,
    Ros2Goal,
    Ros2GoalResult,
    Ros2GoalStatus,
    Ros2Pose,
)
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.solve import Optimal, SolveOptions, SolveReply, SolveRequest
from opportune.schemas.state import FinishedSubtask, Path, RobotState, RunningSubtask
from opportune.schemas.status import RejectedRequest, TaskStatus
from opportune.schemas.task import Subtask, Task, TaskRequest
from opportune.schemas.world import (
    BlockPath,
    ObjectLost,
    PersonSeen,
    UnblockPath,
    VipArrives,
    VipLeaves,
    WorldChange,
)

COFFEE = TaskRequest(type="DeliverDrink", owner="Alice", earliest_start_s=0, latest_end_s=900, priority=10, params={"person": "Alice"})  # fmt: skip
MAKE = Subtask(
    id="t1.make", task_id="t1", type="MakeHotDrink", owner="Alice", start_location="CoffeeMaker",
    end_location="CoffeeMaker", earliest_start_s=0, latest_end_s=900, priority=10, operation_s=300,
    object="HotCoffee", person="Alice",
)  # fmt: skip
DELIVER = Subtask(
    id="t1.deliver", task_id="t1", type="HandOverDrink", owner="Alice", start_location="Office101",
    end_location="Office101", earliest_start_s=0, latest_end_s=900, priority=10, operation_s=60,
    object="HotCoffee", person="Alice", depends_on="t1.make", cooldown_s=360,
    opportunities=["person:Alice"], failures=["object:HotCoffee"],
)  # fmt: skip
STATE = RobotState(
    robot="r", t_s=10, location="Home", held_objects=["Mail"], people_seen={"Alice": "Office101"},
    blocked_paths=[Path(a="Lobby", b="Reception")], vip_present=True,
    running=RunningSubtask(subtask_id="t1.make", started_at_s=0, expected_end_s=300, end_location="CoffeeMaker", progress=0.5),
    finished=FinishedSubtask(subtask_id="t0.visit", outcome="done", t_s=5),
)  # fmt: skip
TASK = Task(id="t1", request=COFFEE, subtasks=[MAKE, DELIVER])
WORLD_CHANGES: list[Any] = [
    BlockPath(a="Lobby", b="Reception", t_s=5),
    UnblockPath(a="Lobby", b="Reception"),
    VipArrives(person="Vera", at="Lobby"),
    VipLeaves(person="Vera"),
    ObjectLost(object="HotCoffee", detail="stolen"),
    PersonSeen(person="Alice", location="Kitchen"),
]

# name -> (the type a peer decodes, a valid example); the names are the schema names' tails
EXAMPLES: dict[str, tuple[Any, Any]] = {
    "UserRequest": (UserRequest, Submit(request=COFFEE)),
    "UserRequest.cancel": (UserRequest, Cancel(task_id="t1-DeliverDrink", reason="not needed")),
    "TaskLayerRequest": (TaskLayerRequest, AddTask(task=TASK)),
    "SolveRequest": (
        SolveRequest,
        SolveRequest(
            map=find_map("office"),
            subtasks=[MAKE, DELIVER],
            state=STATE,
            now_s=10,
            completed={"t0.visit": 5},
            hint=["t1.make"],
            options=SolveOptions(time_limit_s=0.2),
        ),
    ),  # fmt: skip
    "SubtaskCommand": (SubtaskCommand, StartSubtask(subtask=MAKE, t_s=10, expected_end_s=310)),
    "SubtaskCommand.interrupt": (SubtaskCommand, InterruptSubtask(subtask_id="t1.make", t_s=20)),
    "RobotState": (RobotState, STATE),
    "Pose": (
        Pose,
        Pose(
            robot="r",
            t_s=12.5,
            from_location="Corridor1",
            to_location="Kitchen",
            fraction=0.25,
            goal_id="g1",
            goal="CoffeeMaker",
            status="moving",
        ),
    ),
    "WorldChange": (WorldChange, WORLD_CHANGES[0]),
    "WorldChange.vip": (WorldChange, WORLD_CHANGES[2]),
    "TaskPool": (
        TaskPool,
        TaskPool(
            robot="r",
            t_s=10,
            tasks=[PooledTask(task=TASK, state="scheduled", expected_start_s=10, expected_end_s=700)],
        ),
    ),  # fmt: skip
    "TaskLayerReply": (TaskLayerReply, Rejected(errors=[Error(code="pool_full", detail="y", where="z")])),
    "UserReply": (UserReply, Rejected(errors=[Error(code="window_over", detail="y")], task_id="t3-GoTo")),
    "SolveReply": (SolveReply, Optimal(objective=3, entries=[])),
}

# Every schema of the registry (schemas/registry.py), each variant of a union: a valid value.
_ENTRY = ScheduledSubtask(subtask_id="t1.make", task_id="t1", start_s=10, end_s=310, start_location="CoffeeMaker",
                          end_location="CoffeeMaker", priority=10)  # fmt: skip
_FAILURE = Failure(parameter="blocked_path", t_s=5, detail="Lobby-Reception", tasks=["t1"])
_FAULT = Error(code="missing_parameter", detail="GoTo needs parameter 'room'", where="request.params")
_REFUSED = RejectedRequest(task_id="t2-GoTo", t_s=12, request=COFFEE, errors=[_FAULT])
BY_SCHEMA: dict[str, list[Any]] = {
    "opportune.Map": [find_map("office")],
    "opportune.TaskRequest": [COFFEE],
    "opportune.Task": [TASK],
    "opportune.Subtask": [MAKE, DELIVER],
    "opportune.Error": [Error(code="unknown_location", detail="no Kitchen2", where="$.params.room")],
    "opportune.TaskStatus": [TaskStatus(task_id="t1", state="scheduled", t_s=10, expected_start_s=10, expected_end_s=700),
                             TaskStatus(task_id="t2-GoTo", state="rejected", t_s=12, reason="request.params: x",
                                        request=COFFEE, errors=[_FAULT])],  # fmt: skip
    "opportune.TaskPool": [EXAMPLES["TaskPool"][1]],
    "opportune.Schedule": [Schedule(robot="r", computed_at_s=10, entries=[_ENTRY], objective=3100)],
    "opportune.RobotState": [STATE],
    "opportune.Event": [Opportunity(parameter="vip", t_s=5, tasks=["t1"]), _FAILURE],
    "opportune.Decision": [Decision(t_s=5, action="cancel", task_id="t1", reason="blocked", step="failure_cancel_next",
                                    events=[_FAILURE], invariants=["blocked_path"], gains={"cancel t1": 3})],  # fmt: skip
    "opportune.Assignment": [Assignment(t_s=1, action="assign", task_id="t1-GoTo", policy="cost", request=COFFEE, robot="r1",
                                        quotes=[RobotQuote(robot="r1", cost=5, without=1, with_task=6)])],  # fmt: skip
    "opportune.SubtaskCommand": [EXAMPLES["SubtaskCommand"][1], EXAMPLES["SubtaskCommand.interrupt"][1]],
    "opportune.WorldChange": WORLD_CHANGES,
    "opportune.NavCommand": [NavGoal(goal_id="g1", t_s=1.0, start="Home", to="Lab", avoid=[Path(a="Lobby", b="Reception")]),
                             NavStop(goal_id="g1", t_s=2.0)],  # fmt: skip
    "opportune.Pose": [EXAMPLES["Pose"][1]],
    "opportune.SolveRequest": [EXAMPLES["SolveRequest"][1]],
    "opportune.SolveReply": [Optimal(objective=3, entries=[_ENTRY])],
    "opportune.UserRequest": [EXAMPLES["UserRequest"][1], EXAMPLES["UserRequest.cancel"][1], GetHistory()],
    "opportune.UserReply": [Accepted(task_id="t1-GoTo"), EXAMPLES["UserReply"][1], History(rejected=[_REFUSED])],
    "opportune.Refused": [Refused(key="opportune/r/srv/user", peer="user", error=Error(code="malformed_json", detail="x"),
                                  size_bytes=10)],  # fmt: skip
    "opportune.TaskLayerRequest": [AddTask(task=TASK), Cancel(task_id="t1"), GetSnapshot(), GetQuote(task=TASK)],
    "opportune.TaskLayerReply": [Accepted(task_id="t1"), EXAMPLES["TaskLayerReply"][1],
                                 Snapshot(pool=EXAMPLES["TaskPool"][1], schedule=Schedule(), state=STATE,
                                          rejected=[_REFUSED]),
                                 Quote(without=EXAMPLES["SolveRequest"][1], with_task=EXAMPLES["SolveRequest"][1])],  # fmt: skip
    "opportune.GetClock": [GetClock()],
    "opportune.ClockStart": [ClockStart(epoch=1.5e9, speed=60, host="base", answered_at=1.5e9),
                             ClockStart(epoch=1.5e9, speed=60, host="local", answered_at=1.5e9,
                                        timezone="Europe/Madrid", origin=1.5e9 - 600, stated=True)],  # fmt: skip
    "opportune.GetSchema": [GetSchema()],
    "opportune.TopicSchema": [TopicSchema(schema="example.Moves", key="opportune/r/data/moves", kind="publication",
                                          json_schema='{"type": "object"}')],  # fmt: skip
    "opportune.GetSnapshot": [GetSnapshot()],
    "opportune.Snapshot": [Snapshot(pool=EXAMPLES["TaskPool"][1], schedule=Schedule(), state=STATE)],
    "opportune.GetHeard": [GetHeard()],
    "opportune.Heard": [Heard(peer="task", heard=["scheduler", "subtask", "task", "user"]), Heard(peer="user")],
    "opportune.Liveliness": [Liveliness(peer="task", alive=True)],
    "opportune.LogLine": [LogLine(peer="task", level="WARNING", message="the scheduler is gone", t_s=30,
                                  wall=1.5e9, logger="opportune.task", file="peer.py", line=88, dropped=2)],  # fmt: skip
    "opportune.OperationCommand": [StartOperation(op_id="o1", t_s=3.0, subtask_id="t1.pick", operation="PickUp",
                                                  location="MailRoom", object="Mail"),
                                   StopOperation(op_id="o1", t_s=4.0)],  # fmt: skip
    "opportune.OperationResult": [OperationResult(op_id="o1", t_s=5.0, outcome="failed", detail="gripper jammed")],
    "opportune.Ros2Sent": [Ros2Goal(t_s=1.0, goal_id="g1", send=1, location="Corridor1", x=0.0, y=0.0, yaw=0.0,
                                    frame="map", to="/goal_pose", ros_s=1.7e9),
                           Ros2Cancel(t_s=2.0, goal_id="g1", send=1, uuid="0" * 32, to="/navigate_to_pose/_action/cancel_goal"),
                           Ros2Call(t_s=3.0, op_id="o1", operation="PickUp", to="/pick_up")],  # fmt: skip
    "opportune.Ros2Heard": [Ros2GoalStatus(t_s=1.5, uuid="a" * 32, status="EXECUTING", code=2, send=1, goal_id="g1"),
                            Ros2CancelReply(t_s=2.1, uuid="a" * 32, return_code=0, meaning="ERROR_NONE",
                                            canceling=["a" * 32]),
                            Ros2CallReply(t_s=3.5, op_id="o1", to="/pick_up", success=True, message="picked"),
                            Ros2GoalResult(t_s=3.6, uuid="a" * 32, status="ABORTED", said="error_code 104: no path")],  # fmt: skip
    "opportune.Ros2Pose": [Ros2Pose(t_s=1.2, x=-15.0, y=0.0, yaw=0.0, frame="map", source="/amcl_pose",
                                    from_location="Home", to_location="Corridor1", fraction=0.5)],  # fmt: skip
}

HUGE_NUMBERS = [10**30, -(10**30), 2**63, -1, 1e308, -0.0, 315_360_001]
ODD_VALUES: list[Any] = [None, True, "", "x" * 100_000, "🤖" * 70, "a/b", "**", [], {}, [1, [2, [3]]], 3.5]
UNKNOWN_WORDS = ["teleport", "exploded", "TELEPORT", "Submit", "", "start ", "null"]


def _places(doc: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every place in ``doc``: the root, each key of each object, each item of each list."""
    out = [path]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _places(v, (*path, k))
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            out += _places(v, (*path, k))
    return out


def _at(doc: Any, path: tuple[Any, ...]) -> Any:
    for step in path:
        doc = doc[step]
    return doc


def broken(doc: Any, rng: random.Random) -> Any:
    """``doc`` with one place broken (a copy; the result may, rarely, still be valid)."""
    doc = copy.deepcopy(doc)
    path = rng.choice(_places(doc))
    parent = _at(doc, path[:-1]) if path else None
    value = _at(doc, path)
    how = rng.choice(["type", "number", "odd", "enum", "remove", "add", "reverse"])

    def put(new: Any) -> Any:
        if not path:
            return new
        assert parent is not None  # a path of one step or more has a parent
        parent[path[-1]] = new
        return doc

    if how == "number":
        return put(rng.choice(HUGE_NUMBERS))
    if how == "odd":
        return put(copy.deepcopy(rng.choice(ODD_VALUES)))
    if how == "enum":
        return put(rng.choice(UNKNOWN_WORDS))
    if how == "type":  # the same content in another JSON type
        swapped = {int: str, float: str, str: int, bool: str, list: dict, dict: list}.get(type(value), str)
        try:
            return put(swapped(value) if swapped is not int else len(value))
        except (TypeError, ValueError):
            return put(str(value))
    if how == "remove" and isinstance(parent, dict):
        del parent[path[-1]]
        return doc
    if how == "reverse":
        target = value if isinstance(value, dict) else parent
        if isinstance(target, dict) and {"earliest_start_s", "latest_end_s"} <= target.keys():
            target["earliest_start_s"], target["latest_end_s"] = (
                target["latest_end_s"] + 1,
                target["earliest_start_s"],
            )
            return doc
    holder = value if isinstance(value, dict) else parent
    if isinstance(holder, dict):  # "add", and the fallback of the others: an unknown field
        holder[rng.choice(["evil", "__proto__", "type2", "x" * 300])] = rng.choice(HUGE_NUMBERS)
        return doc
    return put(rng.choice(UNKNOWN_WORDS))


def garbage(rng: random.Random) -> bytes:
    """A payload that is not a message at all."""
    kind = rng.randrange(5)
    if kind == 0:
        return rng.randbytes(rng.randrange(0, 300))
    if kind == 1:
        return b""
    if kind == 2:
        depth = rng.choice([100, 1000, 10_000])
        return b"[" * depth + b"]" * depth
    if kind == 3:
        return b'{"type": "submit", "request": ' + b"9" * 5000 + b"}"
    return rng.choice([b"null", b"true", b"[]", b'"submit"', b"{", b'{"type": 1}', b"NaN", b'{"a":1,"a":2}'])
