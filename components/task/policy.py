"""The repair policy's pure core: what to try when the scheduler finds no plan.

The slides ("If the scheduler cannot find a suitable plan"):

- **failures**: cancel the next task, the one with the lowest priority first,
  then (a tie) the one with the smallest time window that overlaps another;
  try again, and repeat until a schedule exists;  once one exists after
  cancelling several, each of them is put back in turn (the highest priority
  first) and stays if a plan still holds it, so a repair cancels no more than
  it must: a set no task of which can be put back alone;
- **opportunities**: 1) try to redo the current subtask later (interrupt it,
  keep it in the pool); 2) else redo the whole current task (every subtask
  again: a new coffee); 3) else cancel either the current task or the new
  one, whichever leaves the larger gain ``g = sum of the priorities of the
  scheduled tasks``.

A :class:`Repair` is one such search.  It proposes a :class:`Trial` (a change
of the pool to solve with), is told whether the scheduler found a plan for
it, and proposes the next, until it settles on one (``chosen``) or has nothing
left to try.  The task layer runs the solves; this module only decides.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal

from opportune.schemas.decisions import PolicyStep
from opportune.schemas.schedule import ScheduledSubtask

# What caused the search: a failure, or an opportunity (a new task, a VIP, a person met).
RepairKind = Literal["failure", "opportunity"]
# The slides' step 3: cancel the current task or the new one, whichever leaves the larger gain.
CANCEL_STEPS: frozenset[PolicyStep] = frozenset({"opportunity_cancel_current", "opportunity_cancel_new"})


@dataclass(frozen=True)
class TaskView:
    """What the policy needs to know of a task in the pool."""

    task_id: str
    priority: int
    earliest_start_s: int
    latest_end_s: int
    since_s: int = 0  # when it entered the pool (the newest goes last at equal rank)

    @property
    def window_s(self) -> int:
        return self.latest_end_s - self.earliest_start_s


@dataclass(frozen=True)
class Trial:
    """A change of the pool to solve with."""

    step: PolicyStep
    reason: str
    cancel: tuple[str, ...] = ()  # tasks taken out
    interrupt: bool = False  # stop the running subtask now; it stays in the pool, to redo later
    redo_task: str | None = None  # every subtask of this task again (its done ones too)
    restores: str | None = None  # the cancelled task this trial puts back (the others stay out)
    why: tuple[tuple[str, str], ...] = ()  # per cancelled task, why it was the one chosen
    relocate: tuple[str, str] | None = None  # (subtask, location): done where its person is now

    def why_of(self, task_id: str) -> str:
        """The reason the cancelled ``task_id`` is told (each its own)."""
        return dict(self.why).get(task_id, self.reason)

    def label(self) -> str:
        """What the trial changes, in a few words (the decision lists them)."""
        parts = []
        if self.relocate is not None:
            parts.append(f"relocate {self.relocate[0]} to {self.relocate[1]}")
        if self.restores is not None:
            parts.append(f"put back {self.restores}")
        if self.interrupt:
            parts.append("interrupt the current subtask")
        if self.redo_task is not None:
            parts.append(f"redo {self.redo_task}")
        if self.cancel:
            parts.append("cancel " + ", ".join(self.cancel))
        return ", ".join(parts) or "as it is"


def overlaps(a: TaskView, others: Sequence[TaskView]) -> bool:
    return any(
        o.task_id != a.task_id and a.earliest_start_s < o.latest_end_s and o.earliest_start_s < a.latest_end_s
        for o in others
    )


def failure_order(tasks: Sequence[TaskView]) -> list[TaskView]:
    """The order tasks are cancelled in on a failure: lowest priority first; at
    equal priority a task whose window overlaps another's, smallest window
    first, before one that overlaps nothing; then the newest."""
    return sorted(
        tasks,
        key=lambda t: (t.priority, 0 if overlaps(t, tasks) else 1, t.window_s, -t.since_s, t.task_id),
    )


def last(ranked: list[TaskView], protected: Sequence[str]) -> list[TaskView]:
    """``ranked`` with the ``protected`` tasks moved to its end (each keeping its rank among them)."""
    return sorted(ranked, key=lambda t: t.task_id in protected)


def gain(tasks: Sequence[TaskView], cancelled: Sequence[str]) -> int:
    """g: the sum of the priorities of the tasks left to schedule."""
    return sum(t.priority for t in tasks if t.task_id not in cancelled)


@dataclass
class Repair:
    """One search for a pool the scheduler can plan.

    ``kind`` is "failure" or "opportunity"; ``current`` the task under way (its
    subtask running, or some of its subtasks done), ``running`` whether a
    subtask of it runs now, ``redoable`` whether it has anything to redo
    (a done or running subtask); ``new`` the tasks the opportunity brought.
    """

    # whether a plan that makes a task late (a soft window) is weighed against what hard
    # windows would cancel (task/lateness.py); the slides' policy takes the scheduler's plan
    weighs_lateness: ClassVar[bool] = False

    kind: RepairKind
    tasks: list[TaskView]
    current: str | None = None
    running: bool = False
    redoable: bool = False
    new: tuple[str, ...] = ()
    cause: str = ""
    # The task the last repair interrupted and the tasks it made room for: the
    # next repair cancels them only when every other task has been tried (an
    # interruption followed by the cancellation of either bought nothing).
    protected: tuple[str, ...] = ()
    chosen: Trial | None = None
    solved: Trial | None = None  # the trial whose plan carries out ``chosen`` (the same, but for its reasons)
    gains: dict[Trial, int] = field(default_factory=dict)  # an alternative solved with a plan -> g
    tried: list[tuple[Trial, bool]] = field(default_factory=list)
    _queue: list[Trial] = field(default_factory=list)
    _started: bool = False
    _why: dict[str, str] = field(default_factory=dict)  # cancelled task -> why it was chosen
    _best: Trial | None = None  # while putting back: the smallest cancellation with a plan so far
    _first: Trial | None = None  # the first cancellation that had a plan
    _to_restore: list[str] = field(default_factory=list)  # cancelled tasks still to try putting back

    def said(self, trial: Trial) -> str:
        """How a decision names ``trial`` among the alternatives compared (the slides': what it cancels)."""
        return "cancel " + ", ".join(trial.cancel)

    def gains_said(self) -> dict[str, int]:
        """The gains compared, as a decision lists them (``{"cancel t2-AttendVIP": 5}``)."""
        return {self.said(t): g for t, g in self.gains.items()}

    def tried_lines(self) -> list[str]:
        """Each trial solved and what came of it, in order (for the decision)."""
        return [f"{t.label()}: {'a plan' if ok else 'no plan'}" for t, ok in self.tried]

    def next(self) -> Trial | None:
        """The next trial to solve, or None when settled or out of options."""
        if self.chosen is not None:
            return None
        if not self._started:
            self._started = True
            self._queue = self._opportunity() if self.kind == "opportunity" else []
            if not self._queue:
                self._queue = self._failure([])
        return self._queue[0] if self._queue else None

    def seen_plan(self, trial: Trial, entries: list[ScheduledSubtask]) -> None:
        """The plan solved for ``trial`` (its reply's entries), before its outcome: the
        look-ahead policy values it against sampled futures; the others need only the outcome."""

    def loss(self, trial: Trial) -> float:
        """What carrying out ``trial`` throws away, in priorities: here the gain it
        gives up (the priorities it cancels)."""
        return float(sum(t.priority for t in self.tasks if t.task_id in trial.cancel))

    def outcome(
        self, trial: Trial, feasible: bool, planned: frozenset[str] | None = None, late: float = 0.0
    ) -> None:
        """The scheduler's answer for ``trial`` (the one :meth:`next` gave);
        ``planned``: the tasks its plan holds, ``late``: the loss of the lateness
        its plan has (task/lateness.py; both for the weighed policy)."""
        assert self._queue and self._queue[0] == trial, "outcome for a trial not proposed"
        self._queue.pop(0)
        feasible = feasible and self.keeps_new(trial, planned)
        self.tried.append((trial, feasible))
        if trial.step in CANCEL_STEPS:
            self._gain_outcome(trial, feasible)
        elif trial.step == "failure_cancel_next":
            self._failure_outcome(trial, feasible)
        elif feasible:
            self.chosen = self.solved = trial
        elif not self._queue:
            # the opportunity's steps are spent: cancel as for a failure
            self._queue = self._failure([])

    def keeps_new(self, trial: Trial, planned: frozenset[str] | None) -> bool:
        """Whether the plan solved for ``trial`` (its reply's entries, ``planned``)
        holds every new task an interruption is made for: an interruption whose
        plan leaves one out throws work away for nothing, and is not taken."""
        if not trial.interrupt or planned is None:
            return True
        return all(t in trial.cancel or t in planned for t in self.new)

    def _failure_outcome(self, trial: Trial, feasible: bool) -> None:
        if trial.restores is not None:
            self._restore_outcome(trial, feasible)
        elif feasible and len(trial.cancel) > 1:
            # A plan after cancelling several: try to keep each of them.
            self._best = self._first = trial
            by_rank = {t.task_id: k for k, t in enumerate(self._rank(self.tasks))}
            self._to_restore = sorted(trial.cancel, key=lambda t: -by_rank.get(t, 0))
            self._restore_next()
        elif feasible:
            self.chosen = self.solved = trial
        elif not self._queue:
            self._queue = self._failure(list(trial.cancel))

    def _rank(self, tasks: Sequence[TaskView]) -> list[TaskView]:
        """The order tasks are cancelled in on a failure (the slides' order), the
        protected tasks last."""
        return last(failure_order(tasks), self.protected)

    # -- the opportunity's steps -------------------------------------------
    def _opportunity(self) -> list[Trial]:
        steps: list[Trial] = []
        cur = self.current
        if cur is not None and self.running:
            steps.append(
                Trial(
                    step="opportunity_redo_subtask",
                    interrupt=True,
                    reason=f"{self.cause}: the current subtask of {cur} is interrupted and redone later",
                )
            )
        if cur is not None and self.redoable:
            steps.append(
                Trial(
                    step="opportunity_redo_task",
                    interrupt=self.running,
                    redo_task=cur,
                    reason=f"{self.cause}: {cur} is redone from its first subtask",
                )
            )
        new = tuple(n for n in self.new if n != cur)
        if cur is not None and new:
            steps.append(
                Trial(
                    step="opportunity_cancel_current",
                    cancel=(cur,),
                    interrupt=self.running,
                    reason=f"{self.cause}: {cur} is cancelled for {', '.join(new)}, which keeps the larger gain",
                )
            )
        # With no task under way there is nothing to weigh the new one against:
        # the failure order (lowest priority first) decides.
        if cur is not None and new:
            steps.append(
                Trial(
                    step="opportunity_cancel_new",
                    cancel=new,
                    reason=f"{self.cause}: {', '.join(new)} cannot be fitted in and is cancelled, "
                    "which keeps the larger gain",
                )
            )
        return steps

    def _gain_outcome(self, trial: Trial, feasible: bool) -> None:
        if feasible:
            self.gains[trial] = gain(self.tasks, trial.cancel)
        if any(t.step in CANCEL_STEPS for t in self._queue):
            return  # the other alternative still to solve
        feasible_ones = [t for t, ok in self.tried if ok and t.step in CANCEL_STEPS]
        if not feasible_ones:
            self._queue = self._failure([])
            return
        # The larger gain wins; at equal gain the task under way is kept (the
        # work done on it is not thrown away): cancel the new one.
        best = max(
            feasible_ones,
            key=lambda t: (self.gains[t], t.step == "opportunity_cancel_new"),
        )
        self.chosen = self.solved = best

    # -- the failure's step ------------------------------------------------
    def _failure(self, cancelled: list[str]) -> list[Trial]:
        left = [t for t in self.tasks if t.task_id not in cancelled]
        ranked = self._rank(left)
        if not ranked:
            return []
        victim = ranked[0]
        tied = [t for t in left if t.priority == victim.priority]
        why = f"lowest priority ({victim.priority})"
        if len(tied) > 1:
            why += (
                f", the smallest window ({victim.window_s} s) overlapping another"
                if overlaps(victim, left)
                else ""
            )
        self._why[victim.task_id] = why
        cancel = (*cancelled, victim.task_id)
        return [self._cancelling(cancel, f"{victim.task_id} is cancelled: {why}")]

    def _cancelling(self, cancel: tuple[str, ...], what: str, restores: str | None = None) -> Trial:
        """The failure trial that cancels ``cancel``, each task with its own reason."""
        head = f"{self.cause}: no plan holds every task"
        return Trial(
            step="failure_cancel_next",
            cancel=cancel,
            interrupt=bool(self.running and self.current in cancel),
            reason=f"{head}; {what}",
            restores=restores,
            why=tuple((t, f"{head}; {t} is cancelled: {self._why.get(t, 'no plan holds it')}") for t in cancel),
        )

    # -- putting back what a failure cancelled -------------------------------
    def _restore_next(self) -> None:
        """The next cancelled task to try putting back, or the settled choice."""
        assert self._best is not None
        while self._to_restore:
            task_id = self._to_restore.pop(0)
            kept = tuple(t for t in self._best.cancel if t != task_id)
            if not kept:  # that is the pool the scheduler had no plan for
                self._why[task_id] = self._why.get(task_id, "no plan holds it") + "; with it no plan holds every task"
                continue
            self._queue = [self._cancelling(kept, f"{task_id} put back", restores=task_id)]
            return
        best = self._best
        assert self._first is not None
        back = [t for t in self._first.cancel if t not in best.cancel]
        names = ", ".join(best.cancel)
        said = f"{', '.join(back)} put back" if back else "none could be put back"
        self.solved = best
        self.chosen = dataclasses.replace(
            self._cancelling(best.cancel, ""),
            restores=None,
            reason=f"{self.cause}: no plan holds every task; {names} cancelled "
            f"(each cancelled task tried back, the highest priority first: {said})",
        )

    def _restore_outcome(self, trial: Trial, feasible: bool) -> None:
        assert trial.restores is not None
        if feasible:
            self._best = trial  # it stays: a plan holds it
        else:
            self._why[trial.restores] = (
                self._why.get(trial.restores, "no plan holds it") + "; putting it back left no plan"
            )
        self._restore_next()
