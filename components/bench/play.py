"""A mission played in-process through the pure cores: user layer, task layer
(monitor and repair policy), scheduler, simulated robot.  No Zenoh, no clock.

Time jumps from one moment something can happen to the next (a scenario
event, the robot reaching a location or ending an operation, a planned start,
a running subtask's timeout, the second after anything happened), so a
morning of several hours plays in the time its solves take.  At each moment
the order is that of the peers: the scenario's events, then the task layer's
step (its solves answered at once), the commands to the robot, then the
robot's state.

:func:`play` returns what a user and the bench need to judge the run: every
status, decision, event and command, the solves with their CPU time, and per
task its arrival, priority, first start and end (:class:`Played`);
:func:`measure` sums it up (:class:`Measures`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.task.held import Repairing
from opportune.components.task.monitor import TIMEOUT_GRACE_S
from opportune.components.task.policy import Repair
from opportune.components.user.core import Faults, UserLayer
from opportune.components.world.scenario import Cancellation, Change, Scenario, Submission
from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Event
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import NoSolutionInTime, Scheduled, SolveOptions, SolveReply, SolveRequest
from opportune.schemas.status import TaskStatus

Solver = Callable[[SolveRequest], SolveReply]
# Solve fast, as the deployments do (deploy/office.toml): 2 s, 5 % gap.
BENCH_OPTIONS = SolveOptions(time_limit_s=2.0, gap=0.05)
TERMINAL = ("done", "cancelled", "rejected")


@dataclass
class Solve:
    """One solve the task layer asked for."""

    t_s: int
    request: SolveRequest
    reply: SolveReply
    cpu_s: float  # process CPU time of the solve (HiGHS runs in this process, one thread)
    trial: bool  # a repair's trial (not the plain reschedule)


@dataclass
class Run:
    """A subtask the robot ran: from its start command to how it ended."""

    subtask_id: str
    task_id: str
    start_s: int
    end_s: int | None = None
    outcome: str = ""  # done, interrupted, failed
    step: str | None = None  # interrupted: the decision's policy step ("" an owner's cancel)


@dataclass
class Played:
    scenario: str
    statuses: list[TaskStatus] = field(default_factory=list)
    decisions: list[Decision] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    solves: list[Solve] = field(default_factory=list)
    runs: list[Run] = field(default_factory=list)
    names: dict[str, str] = field(default_factory=dict)  # scenario name -> task id
    rejected: dict[str, str] = field(default_factory=dict)  # task id -> why the user layer refused it
    arrival: dict[str, int] = field(default_factory=dict)  # task id -> submission time
    priority: dict[str, int] = field(default_factory=dict)
    owner_cancelled: set[str] = field(default_factory=set)
    schedules: list[tuple[int, list[ScheduledSubtask]]] = field(default_factory=list)  # each plan applied
    end_s: int = 0
    task: TaskLayer | None = None

    def last(self, name: str) -> TaskStatus:
        tid = self.names[name]
        return [s for s in self.statuses if s.task_id == tid][-1]

    def final(self) -> dict[str, TaskStatus]:
        out: dict[str, TaskStatus] = {}
        for s in self.statuses:
            out[s.task_id] = s
        return out


def play(
    scenario: Scenario,
    options: SolveOptions = BENCH_OPTIONS,
    *,
    policy: str | type[Repair] = "slides",
    solver: Solver = solve_request,
    start: str = "Home",
    horizon_s: int | None = None,
) -> Played:
    """Play ``scenario`` to its end: every task over and no event left (or the
    horizon: an hour past the last window's end)."""
    office = find_map("office")
    user = UserLayer(find_catalog(), office)
    task = TaskLayer(office, "bench", options, policy=policy)
    robot = SimRobot(office, task.pool.robot, start)
    events = list(scenario.events)
    out = Played(scenario=scenario.source, task=task)
    ends = [e.request.latest_end_s for e in events if isinstance(e, Submission)]
    horizon = horizon_s if horizon_s is not None else max([scenario.last_s, *ends]) + 3600
    running: dict[str, Run] = {}
    finished = robot.finished

    def noticed() -> None:  # the robot ended a subtask (on its own, or in a command or change)
        nonlocal finished
        if robot.finished is not None and robot.finished is not finished:
            finished = robot.finished
            _ended(running, finished.subtask_id, finished.t_s, finished.outcome)

    now = 0
    task.on_state(robot.state(0), 0)
    while True:
        busy = False
        while events and events[0].at_s <= now:
            busy = True
            _world(events.pop(0), now, user, task, robot, out)
            noticed()
        step = task.step(now)
        commands, changed = list(step.commands), step.pool_changed
        out.decisions += step.decisions
        out.events += step.events
        while step.solve is not None:
            request = step.solve
            cpu = time.process_time()
            reply = solver(request)
            cpu = time.process_time() - cpu
            out.solves.append(Solve(now, request, reply, cpu, trial=isinstance(task.pool.phase, Repairing)))
            task.on_solve_reply(reply, now)
            step = task.step(now)
            commands += step.commands
            changed |= step.pool_changed
            out.decisions += step.decisions
            out.events += step.events
        steps = {d.subtask_id: d.step for d in out.decisions[-20:] if d.action == "interrupt"}
        for cmd in commands:
            busy = True
            if isinstance(cmd, StartSubtask):
                problems = robot.start(cmd, now)
                assert problems == [], problems
                run = Run(cmd.subtask.id, cmd.subtask.task_id, now)
                running[cmd.subtask.id] = run
                out.runs.append(run)
            elif isinstance(cmd, InterruptSubtask):
                if cmd.subtask_id in running:
                    running[cmd.subtask_id].step = steps.get(cmd.subtask_id, "")
                robot.interrupt(cmd, now)
            noticed()
        if changed:
            out.statuses += user.on_pool(task.task_pool(now))
            entries = list(task.pool.kept.schedule.entries)
            if not out.schedules or entries != out.schedules[-1][1]:
                out.schedules.append((now, entries))
        if (not events and all(h.state in TERMINAL for h in task.pool.kept.tasks.values())) or now >= horizon:
            break
        nxt = _next_moment(now, busy or bool(step.decisions), events, robot, task)
        robot.advance(nxt)
        noticed()
        task.on_state(robot.state(nxt), nxt)
        now = nxt
    out.statuses += user.on_pool(task.task_pool(now))
    out.end_s = now
    return out


def _world(e: object, now: int, user: UserLayer, task: TaskLayer, robot: SimRobot, out: Played) -> None:
    if isinstance(e, Submission):
        tid, made = user.new_task(e.request, now)
        out.arrival[tid] = now
        kind = user.catalog.types.get(e.request.type)
        out.priority[tid] = e.request.priority or (kind.priority if kind else 1)
        if isinstance(made, Faults):  # refused by the user layer, with the reason
            out.statuses += user.rejected(tid, made, now, e.request)
            out.rejected[tid] = "; ".join(x.detail for x in made)
            return
        if e.name is not None:  # a named submission: a later cancellation names it
            out.names[e.name] = tid
        task.add(made, now)
        out.statuses += user.accepted(tid, now)
    elif isinstance(e, Cancellation):
        cancelled = out.names.get(e.name)
        if cancelled is not None:
            held = task.pool.kept.tasks.get(cancelled)
            if held is not None and held.state not in TERMINAL:
                out.owner_cancelled.add(cancelled)
            task.cancel(cancelled, e.reason, now)
    elif isinstance(e, Change):
        robot.apply(e.change, now)


def _ended(running: dict[str, Run], subtask_id: str, t: int, outcome: str) -> None:
    run = running.pop(subtask_id, None)
    if run is not None and run.end_s is None:
        run.end_s, run.outcome = t, outcome


def _next_moment(now: int, busy: bool, events: list, robot: SimRobot, task: TaskLayer) -> int:
    """The next mission second at which anything can happen."""
    if busy:
        return now + 1  # the robot's state after a command, a world change, a decision
    times: list[float] = []
    if events:
        times.append(events[0].at_s)
    job = robot.job
    if job is not None:
        if job.hop is not None:
            times.append(job.hop[1])
        if job.phase == "operate":
            times.append(job.operate_until)
    kept = task.pool.kept
    if kept.running is not None:
        times.append(kept.running.expected_end_s + TIMEOUT_GRACE_S + 1)
    elif job is None:
        times += [e.start_s for e in kept.schedule.entries[:1]]
    nxt = min((math.ceil(t) for t in times), default=now + 60)
    return max(now + 1, nxt)


# -- what a run measures -------------------------------------------------------
@dataclass(frozen=True)
class Measures:
    """One mission under one policy (docs in bench/README.md, "bench policies")."""

    submitted: int
    refused: int  # by the user layer at submission (never servable)
    accepted: int  # by the user layer, less those their owner cancelled
    done: int
    # sum p of the tasks done / sum p of the requests (refused ones too; not those their owner cancelled)
    weighted_done: float
    weighted_end_min: float  # sum p_i (e_i - arrival_i) over the tasks done, in minutes
    cancelled: int  # by the policy or a failed check (not by their owner)
    owner_cancels: int
    cancelled_soon: int  # cancelled within 60 s of their first start
    largest_repair: int  # the most tasks one repair cancelled
    interruptions: int  # by the policy (not an owner's cancel)
    # operation time lost to the policy's interruptions: subtask runs it interrupted, from their
    # start to the interrupt (an owner's cancel of a running task is not counted)
    lost_s: int
    wasted_s: int  # done subtasks thrown away: of tasks cancelled afterwards, or redone
    moved: float  # per reschedule, the share of subtasks still planned whose start moved (>= 1 min)
    broken: int  # plain solves with no plan right after a plan, with nothing new but time
    solves: int
    solve_cpu_s: float


def measure(p: Played) -> Measures:
    final = p.final()
    asked = [t for t in p.priority if t not in p.owner_cancelled]
    accepted = [t for t in asked if t not in p.rejected]
    done = [t for t in accepted if final[t].state == "done"]
    cancelled = [t for t in accepted if final[t].state in ("cancelled", "rejected")]
    first_start: dict[str, int] = {}
    for r in p.runs:
        first_start.setdefault(r.task_id, r.start_s)
    soon = [t for t in cancelled if t in first_start and final[t].t_s - first_start[t] <= 60]
    per_moment: dict[int, set[str]] = {}
    for d in p.decisions:
        if d.action in ("cancel", "reject") and d.task_id and d.task_id not in p.owner_cancelled:
            per_moment.setdefault(d.t_s, set()).add(d.task_id)
    total_p = sum(p.priority[t] for t in asked)
    ends = {t: final[t].t_s for t in done}
    interrupted = [r for r in p.runs if r.outcome == "interrupted" and r.step]
    thrown = {t for t in cancelled} | {d.task_id for d in p.decisions if d.action == "redo" and d.task_id}
    redone_runs = _thrown_runs(p, thrown)
    return Measures(
        submitted=len(p.arrival),
        refused=len(p.rejected),
        accepted=len(accepted),
        done=len(done),
        weighted_done=sum(p.priority[t] for t in done) / total_p if total_p else 1.0,
        weighted_end_min=sum(p.priority[t] * (ends[t] - p.arrival[t]) for t in done) / 60,
        cancelled=len(cancelled),
        owner_cancels=len(p.owner_cancelled),
        cancelled_soon=len(soon),
        largest_repair=max((len(v) for v in per_moment.values()), default=0),
        interruptions=len(interrupted),
        lost_s=sum((r.end_s or r.start_s) - r.start_s for r in interrupted),
        wasted_s=redone_runs,
        moved=_moved(p.schedules),
        broken=_broken(p.solves),
        solves=len(p.solves),
        solve_cpu_s=sum(s.cpu_s for s in p.solves),
    )


def _thrown_runs(p: Played, thrown: set[str]) -> int:
    """Seconds of done subtask runs whose work was thrown away: runs of tasks
    later cancelled, and the runs a redo made again (every done run of a
    subtask redone, but the last)."""
    total = 0
    final = p.final()
    for r in p.runs:
        if r.outcome != "done" or r.end_s is None or r.task_id not in thrown:
            continue
        if final[r.task_id].state == "done" and not _redone(p, r.subtask_id):
            continue
        total += r.end_s - r.start_s
    return total


def _redone(p: Played, subtask_id: str) -> bool:
    return any(r.subtask_id.startswith(subtask_id + ".redo") for r in p.runs)


def _moved(schedules: list[tuple[int, list[ScheduledSubtask]]]) -> float:
    shares = []
    for (_, before), (_, after) in zip(schedules, schedules[1:], strict=False):
        old = {e.subtask_id: e.start_s for e in before}
        common = [e for e in after if e.subtask_id in old]
        if common:
            shares.append(sum(abs(e.start_s - old[e.subtask_id]) >= 60 for e in common) / len(common))
    return sum(shares) / len(shares) if shares else 0.0


def _broken(solves: list[Solve]) -> int:
    """Plain solves with no plan whose pool and world are those of the plan
    just before (only time passed and the robot ran): a plan that broke."""
    broken = 0
    last_ok: SolveRequest | None = None
    for s in solves:
        ok = isinstance(s.reply, Scheduled)
        if s.trial:
            continue
        if ok:
            last_ok = s.request
            continue
        if last_ok is not None and not isinstance(s.reply, NoSolutionInTime):
            same_tasks = {x.id for x in s.request.subtasks} <= {x.id for x in last_ok.subtasks}
            same_world = s.request.state.blocked_paths == last_ok.state.blocked_paths
            if same_tasks and same_world:
                broken += 1
        last_ok = None
    return broken
