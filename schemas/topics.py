"""The wire contract: every topic of a robot's namespace, one row each.

A row says where a topic lives (its key pattern under ``opportune/<robot>/``,
``*`` standing for one chunk such as a task id), its kind (a publication, a
queryable, a liveliness token), what it carries (the msgspec type, hence its
schema name and JSON Schema; a queryable's request and reply), which way it
goes, and the roles that may write it (publish, answer, declare) and read it
(subscribe, ask, watch).  Everything else is derived from this table, with no
second list anywhere:

- the key builder (:meth:`opportune.schemas.keys.Keys.of`);
- the schema registry (:mod:`.registry`), hence the recorder's key -> schema map;
- the access-control rules of the security profiles
  (``components/security/acl.py``: the table's roles, and each peer's own
  resolved keys, so a remapped key stays secured);
- the key table of docs/architecture.md (:func:`markdown`; a test fails when
  it is stale).

Adding a message is one row here and one type.  A layer of one's own brings
its topics the same way, as :class:`Topic` values in its module
(docs/layers.md); they reach a recorder over Zenoh (``schema/<name>``).

Four branches, so that a wildcard on one never sees the others::

    opportune/<robot>/data/...    publications (states up, tasks down, records)
    opportune/<robot>/srv/...     queryables
    opportune/<robot>/alive/...   liveliness tokens, one per peer
    opportune/<robot>/schema/...  the JSON Schemas of the topics layers bring
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from typing import Any, Generic, Literal, TypeVar

from .clock import ClockStart, GetClock
from .commands import SubtaskCommand
from .decisions import Decision
from .events import Event
from .fleet import Assignment
from .logs import LogLine
from .navigation import NavCommand, Pose
from .operations import OperationCommand, OperationResult
from .pool import Snapshot, TaskPool
from .records import GetHeard, GetSchema, Heard, Liveliness, Refused, TopicSchema
from .requests import GetSnapshot, TaskLayerReply, TaskLayerRequest, UserReply, UserRequest
from .ros2 import Ros2Heard, Ros2Pose, Ros2Sent
from .schedule import Schedule
from .solve import SolveReply, SolveRequest
from .state import RobotState
from .status import TaskStatus
from .world import WorldChange

Kind = Literal["publication", "queryable", "liveliness"]
Direction = Literal["up", "down", "service", "record", "presence"]
# Who takes part, by identity: each peer kind, and the processes that are no peers.
Role = Literal[
    "scheduler",
    "task",
    "subtask",
    "navigation",
    "user",
    "world",
    "fleet",
    "recorder",
    "layer",  # any layer of one's own (it answers for the schemas of the topics it brings)
    "launcher",  # `opportune up` / `demo` / `attach`: watches, asks for snapshots, owns the clock
    "observer",  # `opportune observe`: reads only
    "dashboard",  # `opportune dashboard`: reads, submits and cancels like a client
    "client",  # people and programs from outside: submit, cancel, follow statuses
]
PEERS: tuple[Role, ...] = ("scheduler", "task", "subtask", "navigation", "user", "world", "fleet", "recorder", "layer")
EVERYONE: tuple[Role, ...] = (*PEERS, "launcher", "observer", "dashboard", "client")
# Who reads what goes up (states, pools, decisions): the views and the recorder.
WATCHERS: tuple[Role, ...] = ("launcher", "observer", "dashboard", "recorder")
# Who reads what goes down and the records of the queries: the recorder and the operator's launcher.
RECORDERS: tuple[Role, ...] = ("launcher", "recorder")


M = TypeVar("M")  # what a topic carries (a queryable: its request)
R = TypeVar("R")  # a queryable's reply; None for a publication or a token


@dataclass(frozen=True)
class Topic(Generic[M, R]):
    """One row of the wire contract, typed by what it carries: ``Topic[RobotState, None]``,
    ``Topic[SolveRequest, SolveReply]``.  The type parameters are what mypy checks a
    layer's handlers against (opportune.layer's typed roles); ``message`` and ``reply``
    are the same types at run time (a tagged union, so held as ``Any``)."""

    name: str  # the row's own name, stable (``status``)
    pattern: str  # under opportune/<robot>/ (``data/status/*``)
    kind: Kind
    schema: str  # the schema name of what it carries (a queryable: of the request)
    message: Any  # the msgspec type of that (a tagged union allowed)
    direction: Direction
    writers: tuple[Role, ...]  # publish it / answer it / declare it
    readers: tuple[Role, ...]  # subscribe to it / ask it / watch it
    doc: str
    reply_schema: str = ""  # a queryable's reply
    reply: Any = None

    def __post_init__(self) -> None:
        branch = self.pattern.split("/", 1)[0]
        want = {"publication": ("data",), "queryable": ("srv", "schema"), "liveliness": ("alive",)}[self.kind]
        if branch not in want:
            raise ValueError(f"topic {self.name}: a {self.kind} lives under {' or '.join(want)}/, not {branch}/")
        if (self.kind == "queryable") != (self.reply is not None):
            raise ValueError(f"topic {self.name}: a queryable, and only a queryable, has a reply type")

    @property
    def chunks(self) -> int:
        """How many ``*`` the pattern has: the chunks a concrete key fills in."""
        return self.pattern.split("/").count("*")

    def matches(self, rest: str) -> bool:
        """Whether ``rest`` (a key after ``opportune/<robot>/``) is one of this topic's keys."""
        return _regex(self.pattern).match(rest) is not None


@cache
def _regex(pattern: str) -> re.Pattern[str]:
    # no newline anywhere (a key's chunks hold none: schemas/names.py), and "\Z", not "$", which
    # also matches before a last newline: "data/schedule\n" is no schedule's key
    parts = [("[^/\n]+" if p == "*" else "[^\n]*" if p == "**" else re.escape(p)) for p in pattern.split("/")]
    return re.compile("^" + "/".join(parts) + r"\Z")


def _pub(name: str, pattern: str, message: Any, schema: str, direction: Direction,
         writers: tuple[Role, ...], readers: tuple[Role, ...], doc: str) -> Topic[Any, None]:  # fmt: skip
    return Topic(name, pattern, "publication", schema, message, direction, writers, readers, doc)


def publication(
    name: str,
    pattern: str,
    message: Any,
    schema: str,
    doc: str,
    *,
    direction: Direction = "up",
    writers: tuple[Role, ...] = ("layer",),
    readers: tuple[Role, ...] = WATCHERS,
) -> Topic[Any, None]:
    """A topic a layer of one's own brings (docs/layers.md): published by the layer, read by watchers."""
    return Topic(name, pattern, "publication", schema, message, direction, writers, readers, doc)


STATUS: Topic[TaskStatus, None] = _pub("status", "data/status/*", TaskStatus, "opportune.TaskStatus", "up", ("user", "fleet"),
              ("client", "fleet", *WATCHERS),
              "each task's status as it changes: accepted, scheduled (expected start and end), running, "
              "done, cancelled (why), rejected (why, with the request as asked and each fault's code and "
              "place)")  # fmt: skip
POOL: Topic[TaskPool, None] = _pub("pool", "data/pool", TaskPool, "opportune.TaskPool", "up", ("task",), ("user", *WATCHERS),
            "every task, its state and expected times, the subtasks executed with their real times")  # fmt: skip
SCHEDULE: Topic[Schedule, None] = _pub("schedule", "data/schedule", Schedule, "opportune.Schedule", "up", ("task",), ("navigation", *WATCHERS),
                "the chain still to run, the running subtask first (with its real start)")  # fmt: skip
STATE: Topic[RobotState, None] = _pub("state", "data/state", RobotState, "opportune.RobotState", "up", ("subtask",), ("task", "navigation", *WATCHERS),
             "the generalized robot state: location, held objects, people seen, blocked paths, VIP, the "
             "running subtask with progress, how the last one finished; every 0.5 s and on every change")  # fmt: skip
EVENTS: Topic[Event, None] = _pub("events", "data/events", Event, "opportune.Event", "up", ("task", "recorder"), WATCHERS,
              "the monitor's opportunities and failures: the state parameter, domain (every task listing it) "
              "or specific (one task), a detail")  # fmt: skip
DECISIONS: Topic[Decision, None] = _pub("decisions", "data/decisions", Decision, "opportune.Decision", "up", ("task",), WATCHERS,
                 "each reschedule, interrupt, redo, relocate, cancel, reject or keep, with its reason, the "
                 "events that caused it, the policy step, the gains compared, the solve it led to")  # fmt: skip
ASSIGNMENTS: Topic[Assignment, None] = _pub("assignments", "data/assignments", Assignment, "opportune.Assignment", "up", ("fleet",),
                   WATCHERS, "a fleet layer's assignments and moves: which robot does which task, why, and "
                   "every robot's quote (docs/fleet.md)")  # fmt: skip
LOG: Topic[LogLine, None] = _pub("log", "data/log", LogLine, "opportune.LogLine", "up", PEERS, WATCHERS,
          "each peer's log lines (INFO and above), at most a few a second each (the rest counted as "
          "dropped): the dashboard shows them, the recorder writes them as foxglove.Log")  # fmt: skip
COMMAND: Topic[SubtaskCommand, None] = _pub("command", "data/command", SubtaskCommand, "opportune.SubtaskCommand", "down", ("task",),
               ("subtask", *RECORDERS), "start or interrupt a subtask")  # fmt: skip
WORLD: Topic[WorldChange, None] = _pub("world", "data/world", WorldChange, "opportune.WorldChange", "down", ("world",),
             ("subtask", "dashboard", *RECORDERS), "a scenario's world changes: block, unblock, vip, vip_gone, lost, "
             "seen")  # fmt: skip
NAV_GOAL: Topic[NavCommand, None] = _pub("nav_goal", "data/nav/goal", NavCommand, "opportune.NavCommand", "down", ("subtask",),
                ("navigation", *RECORDERS), "a goal for the navigation layer (go from start to a location, "
                "avoiding paths), or stop")  # fmt: skip
NAV_POSE: Topic[Pose, None] = _pub("nav_pose", "data/nav/pose", Pose, "opportune.Pose", "up", ("navigation",), ("subtask", *WATCHERS),
                "the navigation layer's pose: a fraction of the way along an edge, the goal's status; "
                "generalized by the subtask layer to a location")  # fmt: skip
OP_GOAL: Topic[OperationCommand, None] = _pub("op_goal", "data/op/goal", OperationCommand, "opportune.OperationCommand", "down", ("subtask",),
               ("navigation", *RECORDERS), "an operation the layer below does (a ROS 2 robot's service), or stop "
               "it: for the subtask types a deployment names in operations_below")  # fmt: skip
OP_RESULT: Topic[OperationResult, None] = _pub("op_result", "data/op/result", OperationResult, "opportune.OperationResult", "up",
                 ("navigation",), ("subtask", *WATCHERS), "how an operation handed down ended: done, or failed "
                 "and why (the service's answer, or none)")  # fmt: skip
ROS2_SENT: Topic[Ros2Sent, None] = _pub("ros2_sent", "data/ros2/sent", Ros2Sent, "opportune.Ros2Sent", "record", ("navigation",),
                 RECORDERS, "what the ROS 2 bridge sent the robot: each Nav2 goal (a location's pose), cancel_goal, "
                 "operation service call (docs/ros2.md)")  # fmt: skip
ROS2_HEARD: Topic[Ros2Heard, None] = _pub("ros2_heard", "data/ros2/heard", Ros2Heard, "opportune.Ros2Heard", "record", ("navigation",),
                  RECORDERS, "what the ROS 2 bridge heard: each Nav2 goal status change (ours or not), goal "
                  "result (through the action), cancel reply, service answer")  # fmt: skip
ROS2_POSE: Topic[Ros2Pose, None] = _pub("ros2_pose", "data/ros2/pose", Ros2Pose, "opportune.Ros2Pose", "record", ("navigation",),
                 RECORDERS, "the robot's pose as ROS said it (x, y, yaw in the pose table's frame), and where "
                 "on the map the bridge placed it")  # fmt: skip
SOLVE_REQUEST: Topic[SolveRequest, None] = _pub("solve_request", "data/solve/request", SolveRequest, "opportune.SolveRequest", "record",
                     ("task",), RECORDERS, "each solve the task layer asks for, published because queries are "
                     "not recorded (replay --check)")  # fmt: skip
SOLVE_REPLY: Topic[SolveReply, None] = _pub("solve_reply", "data/solve/reply", SolveReply, "opportune.SolveReply", "record", ("task",),
                   RECORDERS, "the scheduler's reply to each, as the task layer got it")  # fmt: skip
USER_REQUEST: Topic[UserRequest, None] = _pub("user_request", "data/user/request", UserRequest, "opportune.UserRequest", "record",
                    ("user",), RECORDERS, "each request the user layer took on srv/user, as it decoded it "
                    "(replay --replace world)")  # fmt: skip
USER_REPLY: Topic[UserReply, None] = _pub("user_reply", "data/user/reply", UserReply, "opportune.UserReply", "record", ("user",),
                  RECORDERS, "the user layer's reply to each, in the same order")  # fmt: skip
REFUSED: Topic[Refused, None] = _pub("refused", "data/refused", Refused, "opportune.Refused", "record", ("user", "fleet"), RECORDERS,
               "an input refused because it did not decode or validate: the error and the payload's size, "
               "never its bytes")  # fmt: skip

USER_SERVICE: Topic[UserRequest, UserReply] = Topic("user_service", "srv/user", "queryable", "opportune.UserRequest", UserRequest, "service",
                     ("user", "fleet"), ("client", "world", "fleet", "launcher", "dashboard"),
                     "submit or cancel a task: accepted {task_id}, or rejected {task_id, errors}; history: "
                     "the requests it rejected, whole (no pool holds them)",
                     "opportune.UserReply", UserReply)  # fmt: skip
TASK_SERVICE: Topic[TaskLayerRequest, TaskLayerReply] = Topic("task_service", "srv/tasks", "queryable", "opportune.TaskLayerRequest", TaskLayerRequest,
                     "service", ("task", "fleet"), ("user", "fleet", "launcher"),
                     "add, cancel, snapshot, quote: the task layer's pool (a snapshot for clients, a quote "
                     "for a fleet's price)", "opportune.TaskLayerReply", TaskLayerReply)  # fmt: skip
POOL_SERVICE: Topic[GetSnapshot, Snapshot] = Topic("pool_service", "srv/pool", "queryable", "opportune.GetSnapshot", GetSnapshot,
                     "service", ("task", "fleet"), ("launcher", "observer", "dashboard"),
                     "the pool, its schedule and the robot, read-only: a snapshot for those who may see the pool "
                     "but not change it (srv/tasks also adds and cancels)", "opportune.Snapshot", Snapshot)  # fmt: skip
SOLVE_SERVICE: Topic[SolveRequest, SolveReply] = Topic("solve_service", "srv/solve", "queryable", "opportune.SolveRequest", SolveRequest,
                      "service", ("scheduler",), ("task", "fleet"), "solve a pool: the schedule and its "
                      "solution type", "opportune.SolveReply", SolveReply)  # fmt: skip
CLOCK_SERVICE: Topic[GetClock, ClockStart] = Topic("clock_service", "srv/clock", "queryable", "opportune.GetClock", GetClock, "service",
                      ("launcher",), ("launcher", "client", "observer", "dashboard"),
                      "the mission clock (epoch, speed) and the building's day (time zone, the moment mission "
                      "time 0 stands for), from every launcher of the deployment: the clock's owner for the "
                      "other hosts (docs/multihost.md), any for a client's times of day",
                      "opportune.ClockStart", ClockStart)  # fmt: skip
SCHEMA_SERVICE: Topic[GetSchema, TopicSchema] = Topic("schema_service", "schema/*", "queryable", "opportune.GetSchema", GetSchema, "service",
                       PEERS, ("recorder", "launcher", "observer", "dashboard"),
                       "the JSON Schema of a topic a layer brings, by schema name (docs/layers.md)",
                       "opportune.TopicSchema", TopicSchema)  # fmt: skip
HEARD_SERVICE: Topic[GetHeard, Heard] = Topic("heard_service", "srv/heard/*", "queryable", "opportune.GetHeard", GetHeard, "service",
                      PEERS, ("launcher",), "the peers whose tokens a peer hears, by its name: a launcher "
                      "checks that every pair of its peers is linked before the mission clock starts",
                      "opportune.Heard", Heard)  # fmt: skip
ALIVE: Topic[Liveliness, None] = Topic("alive", "alive/*", "liveliness", "opportune.Liveliness", Liveliness, "presence", PEERS, EVERYONE,
              "one token per peer, declared last: the peer is ready")  # fmt: skip

TOPICS: tuple[Topic[Any, Any], ...] = (
    STATUS, POOL, SCHEDULE, STATE, EVENTS, DECISIONS, ASSIGNMENTS, LOG, COMMAND, WORLD, NAV_GOAL, NAV_POSE,
    OP_GOAL, OP_RESULT, ROS2_SENT, ROS2_HEARD, ROS2_POSE, SOLVE_REQUEST, SOLVE_REPLY, USER_REQUEST, USER_REPLY, REFUSED,
    USER_SERVICE, TASK_SERVICE, POOL_SERVICE, SOLVE_SERVICE, CLOCK_SERVICE, SCHEMA_SERVICE, HEARD_SERVICE, ALIVE,
)  # fmt: skip


def key_matches(pattern: str, key: str) -> bool:
    """Whether ``key`` is one of the keys of ``pattern`` (``*`` one chunk, ``**`` any)."""
    return _regex(pattern).match(key) is not None


def topic_of(rest: str) -> Topic[Any, Any] | None:
    """The row a key belongs to, from the part after ``opportune/<robot>/``; None if none."""
    for topic in TOPICS:
        if topic.matches(rest):
            return topic
    return None


def markdown() -> str:
    """The key table of docs/architecture.md, made from the rows."""
    lines = [
        "| key (under `opportune/<robot>/`) | kind | payload | from -> to | what |",
        "|---|---|---|---|---|",
    ]
    for t in TOPICS:
        payload = f"`{t.schema}` -> `{t.reply_schema}`" if t.reply_schema else f"`{t.schema}`"
        arrow = f"{', '.join(t.writers)} -> {', '.join(t.readers)}"
        kind = {"publication": f"pub, {t.direction}", "queryable": "queryable", "liveliness": "liveliness"}[t.kind]
        lines.append(f"| `{t.pattern}` | {kind} | {payload} | {arrow} | {t.doc} |")
    return "\n".join(lines) + "\n"


BEGIN, END = "<!-- topics: begin (made by opportune schema) -->\n", "<!-- topics: end -->"


def with_key_table(doc: str) -> str:
    """A doc's text with the key table between its markers made anew from the rows."""
    if BEGIN not in doc or END not in doc:
        raise ValueError(f"the doc has no {BEGIN.strip()} ... {END} markers")
    head, rest = doc.split(BEGIN, 1)
    return head + BEGIN + markdown() + END + rest.split(END, 1)[1]
