"""A scenario of deploy/scenarios/ played on real peers: every layer its own
process, a world peer playing the file, the clock fast; what the peers
published (statuses, decisions, events, states, commands) and the task layer's
final snapshot, and the check that the executed trace, with its real times,
passes the validator."""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec

from opportune.components.domain.building import find_map
from opportune.components.launcher.client import Client
from opportune.components.launcher.deployment import PeerSpec, load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.runtime.collect import Collector
from opportune.components.verify.validator import validate
from opportune.components.world.scenario import find_scenario
from opportune.schemas import topics
from opportune.schemas.commands import StartSubtask, SubtaskCommand
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Event
from opportune.schemas.pool import Snapshot
from opportune.schemas.state import RobotState
from opportune.schemas.status import TaskStatus
from tests.conftest import ROOT, close_and_show, until

LAYERS = ROOT / "tests" / "fixtures" / "layers.toml"
# A mission hour in 36 s.  The scenarios' margins are a minute or more: 0.6 s of wall time
# here, time enough for a process another test's processes keep off a core (at 300x, 0.2 s,
# the parcel_late scenario was cancelled for the lost minute in 2 of 6 runs beside three busy
# loops on this 2-core machine; at 100x in none of 6 beside four).
SPEED = 100
# The robot's real times lag its plan by the dispatch latency: the task layer
# commands a subtask on its next 50 ms tick (5 mission seconds at this speed),
# more on a loaded machine. A plan that meets a window's end exactly is executed
# that much late; the executed trace is judged with this allowance, in mission
# seconds (30: what it was when the scenarios ran at 300x).
LATENESS_S = 30
TERMINAL = {"done", "cancelled", "rejected"}
WATCHED = (topics.STATUS, topics.DECISIONS, topics.EVENTS, topics.STATE, topics.COMMAND)


@dataclass
class Run:
    statuses: list[TaskStatus] = field(default_factory=list)
    decisions: list[Decision] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    states: list[RobotState] = field(default_factory=list)
    commands: list[SubtaskCommand] = field(default_factory=list)
    snapshot: Snapshot | None = None

    def last(self, task_id: str) -> TaskStatus:
        return [s for s in self.statuses if s.task_id == task_id][-1]

    def executed(self) -> list[str]:
        assert self.snapshot is not None
        return [e.subtask_id for e in self.snapshot.pool.executed]

    def steps(self) -> set[tuple[str, str]]:
        return {(d.action, d.step) for d in self.decisions}


def play(name: str, robot: str, policy: str = "slides", speed: float = SPEED) -> Run:
    """Launch the layers (the task layer with repair ``policy``) and a world peer
    playing ``name`` at ``speed``; return once every submitted task is over, with what
    was published."""
    base = load_deployment(LAYERS)
    world = PeerSpec(name="world", kind="world", config={"scenario": name})
    peers = [
        msgspec.structs.replace(p, config={**p.config, "policy": policy}) if p.kind == "task" else p
        for p in base.file.peers
    ]
    deployment = msgspec.structs.replace(base, file=msgspec.structs.replace(base.file, peers=[*peers, world]))
    expected = find_scenario(name).requests
    run = Run()
    launch = Launch(deployment, robot=robot, port=0, echo=None, speed=speed)
    try:
        launch.start()
        assert launch.session is not None
        with Collector(launch.session, launch.keys, WATCHED, keep=True) as heard:

            def last() -> dict[str, str]:
                return {s.task_id: s.state for s in heard.messages(topics.STATUS)}

            def ended() -> bool:
                states = last()
                return len(states) >= expected and all(s in TERMINAL for s in states.values())

            until(f"{name} to end", ended, 60, failed=launch.check, seen=last)
            with Client(robot, [launch.endpoint]) as client:
                snapshot = client.snapshot()
                assert isinstance(snapshot, Snapshot), f"{name}: the pool's snapshot: {snapshot}"
                run.snapshot = snapshot
        run.statuses, run.decisions = heard.messages(topics.STATUS), heard.messages(topics.DECISIONS)
        run.events, run.states = heard.messages(topics.EVENTS), heard.messages(topics.STATE)
        run.commands = heard.messages(topics.COMMAND)
    finally:
        close_and_show(launch)
    return run


def assert_valid_trace(run: Run) -> None:
    """The validator accepts every executed subtask, with its real times.

    The trace is cut where the robot was interrupted: it stopped wherever it
    was (the robot's state says where), and the next segment starts there,
    with what was done before it as completed subtasks (a dependent's
    cool-down counts from their real ends)."""
    assert run.snapshot is not None
    executed = run.snapshot.pool.executed
    # Every subtask the robot was told to run; the very first command may
    # precede this test's subscriber, so the pool's subtasks fill in, and a
    # first run redone since (``x`` became ``x.redo1``) is that one, renamed back.
    subtasks = {s.id: s for p in run.snapshot.pool.tasks for s in p.task.subtasks}
    subtasks |= {c.subtask.id: c.subtask for c in run.commands if isinstance(c, StartSubtask)}
    for e in executed:
        if e.subtask_id not in subtasks and f"{e.subtask_id}.redo1" in subtasks:
            subtasks[e.subtask_id] = msgspec.structs.replace(
                subtasks[f"{e.subtask_id}.redo1"], id=e.subtask_id
            )
    stops = [
        (s.finished.t_s, s.location) for s in run.states if s.finished and s.finished.outcome == "interrupted"
    ]
    stops = sorted(set(stops))
    cuts = [(0, "Home"), *stops]
    completed: dict[str, int] = {}
    for k, (t, where) in enumerate(cuts):
        until = cuts[k + 1][0] if k + 1 < len(cuts) else None
        segment = [e for e in executed if e.start_s >= t and (until is None or e.start_s < until)]
        if segment:
            ran = [_allowing_lateness(subtasks[e.subtask_id]) for e in segment]
            before = [_allowing_lateness(subtasks[i]) for i in completed]
            errors = validate([*before, *ran], find_map("office"), RobotState(location=where), segment[0].start_s,
                              segment, completed=completed)  # fmt: skip
            assert errors == [], errors
        completed.update({e.subtask_id: e.end_s for e in segment})
    assert len(completed) == len(executed)


def _allowing_lateness(sub):  # noqa: ANN001, ANN202
    """``sub`` with its latest end (a soft window's hard end: how late it ends is the
    entry's to say) and cool-down later by the dispatch latency (LATENESS_S)."""
    cooldown = sub.cooldown_s + LATENESS_S if sub.cooldown_s is not None else None
    if sub.late_cost_per_min is not None:
        hard = sub.latest_end_hard_s + LATENESS_S if sub.latest_end_hard_s is not None else None
        return msgspec.structs.replace(sub, latest_end_hard_s=hard, cooldown_s=cooldown)
    return msgspec.structs.replace(sub, latest_end_s=sub.latest_end_s + LATENESS_S, cooldown_s=cooldown)


