"""The monitor's pure core: every scheduled task's invariants against each state.

Each subtask lists, as opportunities and failures, the state parameters it
relies on (schemas/state.py): ``vip``, ``blocked_path``, ``timeout``,
``person:<name>``, ``object:<name>``.  On every state the monitor reads those
parameters off the state, diffs them against the last state, and looks up
only the parameters that changed in an index ``parameter -> subtasks that
list it``; so the cost of a state grows with what changed, not with the size
of the pool times the parameters.

A change becomes an :class:`Opportunity` or a :class:`Failure`:

- ``vip`` appears: a domain opportunity of every task that lists it;
- ``blocked_path`` gains a path: a domain failure of every task that lists it;
- ``timeout``: the running subtask is past its expected end (plus a grace):
  a domain failure of every task that lists it;
- ``object:<o>`` no longer held: a specific failure of the one task the robot
  held it for (its subtask listing the object waits on a done subtask);
- ``person:<p>`` seen somewhere new: a specific opportunity of each task whose
  pending subtask lists it (the person met on the way); no longer seen: a
  specific failure of each task whose pending subtask lists it.

No Zenoh, no clock: state in, events out.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Literal

from opportune.schemas.events import Event, Failure, Opportunity
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask, Task

# A running subtask is late once it is this long past its expected end; the
# simulated robot reports whole seconds, so a second or two is only rounding.
TIMEOUT_GRACE_S = 30

Value = object  # a parameter's value: bool, a location name, a set of paths, None

Kind = Literal["vip", "blocked_path", "timeout", "object", "person"]


@dataclass(frozen=True)
class Parameter:
    """A state parameter as a subtask names it, read: its kind and, for
    ``object:<o>`` and ``person:<p>``, whose (``name``)."""

    kind: Kind
    name: str = ""


def parse(p: str) -> Parameter | None:
    """``p`` read (None: not a parameter the monitor knows, so never an event)."""
    match p.partition(":"):
        case ("vip", "", ""):
            return Parameter("vip")
        case ("blocked_path", "", ""):
            return Parameter("blocked_path")
        case ("timeout", "", ""):
            return Parameter("timeout")
        case ("object", ":", name):
            return Parameter("object", name)
        case ("person", ":", name):
            return Parameter("person", name)
    return None


@dataclass(frozen=True)
class Listing:
    """A subtask that lists a parameter, and as what."""

    task_id: str
    subtask: Subtask
    kind: Literal["opportunity", "failure"]


def parameters(state: RobotState, watched: Iterable[str], timed_out: bool) -> dict[str, Value]:
    """The values of the ``watched`` parameters in ``state`` (only those: a
    person nobody's task names is not read)."""
    held = set(state.held_objects)
    values: dict[str, Value] = {}
    for p in watched:
        match parse(p):
            case Parameter(kind="vip"):
                values[p] = state.vip_present
            case Parameter(kind="blocked_path"):
                values[p] = frozenset(frozenset((b.a, b.b)) for b in state.blocked_paths)
            case Parameter(kind="timeout"):
                values[p] = timed_out
            case Parameter(kind="object", name=name):
                values[p] = name in held
            case Parameter(kind="person", name=name):
                values[p] = state.people_seen.get(name)
    return values


@dataclass
class Monitor:
    """Watches the invariants of every task it is given."""

    index: dict[str, list[Listing]] = field(default_factory=dict)
    tasks: dict[str, Task] = field(default_factory=dict)
    last: dict[str, Value] = field(default_factory=dict)
    last_state: RobotState | None = None
    checked: int = 0  # states checked
    looked_up: int = 0  # parameters looked up in the index (changed ones only)

    # -- which tasks -------------------------------------------------------
    def watch(self, task: Task) -> None:
        self.unwatch(task.id)
        self.tasks[task.id] = task
        for sub in task.subtasks:
            for p in sub.opportunities:
                self.index.setdefault(p, []).append(Listing(task.id, sub, "opportunity"))
            for p in sub.failures:
                self.index.setdefault(p, []).append(Listing(task.id, sub, "failure"))

    def unwatch(self, task_id: str) -> None:
        task = self.tasks.pop(task_id, None)
        if task is None:
            return
        for sub in task.subtasks:
            for p in {*sub.opportunities, *sub.failures}:
                kept = [x for x in self.index.get(p, []) if x.task_id != task_id]
                if kept:
                    self.index[p] = kept
                else:
                    self.index.pop(p, None)
                    self.last.pop(p, None)

    # -- each state --------------------------------------------------------
    def check(
        self,
        state: RobotState,
        completed: Mapping[str, int],
        running: Subtask | None = None,
        running_expected_end_s: int | None = None,
    ) -> list[Event]:
        """The events of ``state``: the watched parameters that changed since
        the last state, each turned into events for the tasks that list it."""
        self.checked += 1
        timed_out = (
            running is not None
            and running_expected_end_s is not None
            and state.t_s > running_expected_end_s + TIMEOUT_GRACE_S
        )
        now = parameters(state, self.index, bool(timed_out))
        fresh = [p for p in now if p not in self.last]
        if fresh and self.last_state is not None:
            # A parameter watched since the last state (a task just added) is
            # compared with what that state said, so a change that comes with
            # the very next state is not taken for the baseline.
            self.last.update(parameters(self.last_state, fresh, False))
        self.last_state = state
        events: list[Event] = []
        for p, value in now.items():
            if p not in self.last:
                self.last[p] = value  # the very first state: the baseline, not a change
                if p == "timeout" and value:
                    events += self._timeout(state, running)
                continue
            before = self.last[p]
            if value == before:
                continue
            self.last[p] = value
            self.looked_up += 1
            events += self._events(p, before, value, state, completed, running)
        return events

    def _events(
        self,
        p: str,
        before: Value,
        value: Value,
        state: RobotState,
        completed: Mapping[str, int],
        running: Subtask | None,
    ) -> list[Event]:
        listings = self.index.get(p, [])
        t = state.t_s
        parameter = parse(p)
        if parameter is None:
            return []
        if parameter.kind == "vip":
            tasks = _tasks(x for x in listings if x.kind == "opportunity")
            if value and tasks:
                return [Opportunity(parameter=p, t_s=t, tasks=tasks, detail="a VIP is waiting")]
            return []
        if parameter.kind == "blocked_path":
            assert isinstance(value, frozenset) and isinstance(before, frozenset)
            new = sorted("-".join(sorted(x)) for x in value - before)
            tasks = _tasks(x for x in listings if x.kind == "failure")
            if new and tasks:
                return [Failure(parameter=p, t_s=t, tasks=tasks, detail=f"path {', '.join(new)} blocked")]
            return []
        if parameter.kind == "timeout":
            return self._timeout(state, running) if value else []
        pending = [x for x in listings if x.subtask.id not in completed]
        if parameter.kind == "object":
            if value:
                return []  # an object picked up is the robot's own doing
            # Stolen: lost while held for a task whose subtask needs it, after
            # the subtask that got it (its dependency) was done.
            hit = [
                x
                for x in pending
                if x.kind == "failure"
                and x.subtask.depends_on is not None
                and x.subtask.depends_on in completed
            ]
            return _specific(Failure, p, t, hit, lambda x: f"{parameter.name} lost while held for {x.subtask.id}")
        if parameter.kind == "person":
            who = parameter.name
            if value is None:
                hit = [x for x in pending if x.kind == "failure"]
                return _specific(Failure, p, t, hit, lambda x: f"{who} is no longer seen")
            # Seen somewhere other than where the subtask expects them, once
            # what it waits on is done: the robot may meet them there (deliver
            # early, on the way).
            hit = [
                x
                for x in pending
                if x.kind == "opportunity"
                and x.subtask.start_location != value
                and (x.subtask.depends_on is None or x.subtask.depends_on in completed)
            ]
            return _specific(Opportunity, p, t, hit, lambda x: f"{who} seen at {value}")
        return []

    def _timeout(self, state: RobotState, running: Subtask | None) -> list[Event]:
        tasks = _tasks(x for x in self.index.get("timeout", []) if x.kind == "failure")
        if not tasks or running is None:
            return []
        return [
            Failure(
                parameter="timeout",
                t_s=state.t_s,
                tasks=tasks,
                detail=f"{running.id} is past its expected end",
            )  # fmt: skip
        ]


def _tasks(listings: Iterable[Listing]) -> list[str]:
    return list(dict.fromkeys(x.task_id for x in listings))


def _specific(event: type[Failure] | type[Opportunity], p: str, t: int, hit: list[Listing],
              detail: Callable[[Listing], str]) -> list[Event]:  # fmt: skip
    """One event a task listing it among ``hit`` (its first listing): specific to that task."""
    return [event(parameter=p, scope="specific", task_id=x.task_id, t_s=t, tasks=[x.task_id], detail=detail(x))
            for x in _first_per_task(hit)]  # fmt: skip


def _first_per_task(listings: list[Listing]) -> list[Listing]:
    seen: dict[str, Listing] = {}
    for x in listings:
        seen.setdefault(x.task_id, x)
    return list(seen.values())
