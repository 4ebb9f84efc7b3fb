"""The improved repair policy ("weighed"): the slides' steps, with what each
one throws away weighed before it is taken.

The slides' policy (policy.py) tries, on an opportunity, to interrupt the
current subtask first, and compares only "cancel the current task" with
"cancel the new one".  Nothing weighs the work an interruption loses, so a
priority-1 errand can stop a priority-10 coffee half made; and a VIP is
turned away when cancelling a lesser errand would have made room.  This
policy looks at every alternative the slides name, and two more, and keeps
the one that loses least:

1. **relocate**: a pending subtask whose person is seen somewhere else now
   (seen before the task arrived, so no event moved it) is tried there;
2. **postpone the current subtask** (the slides' step 1: interrupt it, redo it
   later) and **redo the current task** (step 2), each costing the work it
   throws away: ``p_current x lost / whole``, the share of the current task's
   work lost (the running subtask's time so far, and for step 2 its done
   subtasks too), in the current task's priority;
3. **cancel others**: the slides' failure search (the lowest priority first,
   then the smallest overlapping window; each put back in turn) over the
   tasks other than the current and the new ones, with no interruption;
4. **cancel the current task** and **cancel the new one** (step 3), each
   losing the priorities it cancels (the current task's work is lost with it).

The loss of an alternative is the sum of the priorities it cancels plus its
interruption cost; the least loss wins, then no interruption, then fewer
tasks cancelled.  An interruption is committed only if its plan holds every
task it was made for.  A plan that keeps every task with no interruption ends
the search at once; so does an interruption cheaper than any cancellation
could be.  When nothing works, it cancels as for a failure.

On a failure the slides' order stands, but a task under way ranks by its
priority plus the work it would lose, so a coffee half made is not the first
thing cancelled when an errand of the same priority is not started yet.

Each decision says what was weighed: the losses of every alternative solved
(``losses``, in the reason) and the gains ``g`` (``gains``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal

from .policy import Repair, TaskView, Trial, failure_order, gain, last, overlaps

# Where the search is: not started, keeping every task, cancelling others, the slides'
# step 3, or cancelling as for a failure.
Phase = Literal["", "keep_all", "others", "cancel", "failure"]


@dataclass(frozen=True)
class Situation:
    """What the task layer knows of the work under way, for weighing."""

    spent_s: int = 0  # the running subtask's time so far: lost if it is interrupted
    done_s: int = 0  # the current task's done subtasks' time: lost too if it is redone
    whole_s: int = 1  # the current task's whole work (done, running, to do), least estimate
    # (task, subtask, location): a pending subtask whose person is seen somewhere else now
    relocations: tuple[tuple[str, str, str], ...] = ()


@dataclass
class WeighedRepair(Repair):
    weighs_lateness: ClassVar[bool] = True
    # how much of the current task's priority its lost work is worth, per share of it lost
    # (both set on the bench's missions: bench/README.md, "bench policies")
    work_weight: float = 0.75
    swap_margin: float = 2.0  # what cancelling others must gain over turning the new task away
    situation: Situation = field(default_factory=Situation)
    losses: dict[Trial, float] = field(default_factory=dict)  # an alternative solved -> its loss (priority units)
    _phase: Phase = ""
    _options: list[tuple[Trial, float]] = field(default_factory=list)  # feasible alternatives, their loss
    _others: list[str] = field(default_factory=list)  # the "cancel others" search: cancelled so far
    _others_best: Trial | None = None
    _others_restore: list[str] = field(default_factory=list)
    _solved_as: dict[Trial, Trial] = field(default_factory=dict)  # a reworded choice -> the trial solved
    _late: dict[Trial, float] = field(default_factory=dict)  # a trial -> the loss of its plan's lateness

    def said(self, trial: Trial) -> str:
        """This policy's alternatives are more than cancellations: each by what it changes."""
        return trial.label()

    def losses_said(self) -> dict[str, float]:
        """The losses weighed, as the decision's reason lists them."""
        return {self.said(t): loss for t, loss in self.losses.items()}

    # -- what an interruption costs ------------------------------------------
    def interruption_cost(self, redo_task: bool = False) -> float:
        cur = self._view(self.current)
        if cur is None:
            return 0.0
        lost = self.situation.spent_s + (self.situation.done_s if redo_task else 0)
        return round(self.work_weight * cur.priority * min(1.0, lost / max(1, self.situation.whole_s)), 2)

    def _view(self, task_id: str | None) -> TaskView | None:
        return next((t for t in self.tasks if t.task_id == task_id), None)

    # -- the search ------------------------------------------------------------
    def next(self) -> Trial | None:
        if self.chosen is not None:
            return None
        if not self._started:
            self._started = True
            if self.kind == "opportunity":
                self._phase = "keep_all"
                self._queue = self._keep_all()
                if not self._queue:
                    self._advance()
            else:
                self._start_failure()
        return self._queue[0] if self._queue else None

    def outcome(
        self, trial: Trial, feasible: bool, planned: frozenset[str] | None = None, late: float = 0.0
    ) -> None:
        assert self._queue and self._queue[0] == trial, "outcome for a trial not proposed"
        self._queue.pop(0)
        if late:
            self._late[trial] = late  # a plan with a task late (a soft window) loses that too
        feasible = feasible and self.keeps_new(trial, planned)  # never an interruption for nothing
        self.tried.append((trial, feasible))
        if self._phase == "failure":
            self._failure_outcome(trial, feasible)
        elif self._phase == "others":
            self._others_outcome(trial, feasible)
        else:
            self._alternative_outcome(trial, feasible)

    # -- keep every task: relocate, postpone, redo ------------------------------
    def _keep_all(self) -> list[Trial]:
        steps = [
            Trial(step="opportunity_relocate", relocate=(sub, where),
                  reason=f"{self.cause}: {sub} is done at {where}, where its person is now")  # fmt: skip
            for _, sub, where in self.situation.relocations
        ]
        cur = self.current
        if cur is not None and self.running:
            cost = self.interruption_cost()
            steps.append(Trial(step="opportunity_redo_subtask", interrupt=True,
                               reason=f"{self.cause}: the current subtask of {cur} is postponed "
                                      f"(interrupted, redone later; it loses {self.situation.spent_s} s "
                                      f"of {self.situation.whole_s} s of its work, worth {cost:g})"))  # fmt: skip
        if cur is not None and self.redoable:
            cost = self.interruption_cost(redo_task=True)
            steps.append(Trial(step="opportunity_redo_task", interrupt=self.running, redo_task=cur,
                               reason=f"{self.cause}: {cur} is redone from its first subtask (it loses "
                                      f"{self.situation.spent_s + self.situation.done_s} s of "
                                      f"{self.situation.whole_s} s of its work, worth {cost:g})"))  # fmt: skip
        return steps

    def _loss(self, trial: Trial) -> float:
        lost = sum(t.priority for t in self.tasks if t.task_id in trial.cancel) + self._late.get(trial, 0.0)
        if trial.step == "opportunity_redo_subtask":
            return lost + self.interruption_cost()
        if trial.step in ("opportunity_redo_task", "opportunity_cancel_current"):
            # redone, or cancelled: every bit of its work so far is thrown away
            return lost + self.interruption_cost(redo_task=True)
        return float(lost)

    def loss(self, trial: Trial) -> float:
        """The loss of ``trial`` as weighed: its cancellations, its interruption's cost, its lateness."""
        lost = self._loss(trial)
        if trial.step == "failure_cancel_next" and self.running and self.current in trial.cancel:
            lost += self.interruption_cost(redo_task=True)  # the task under way, cancelled: its work too
        return round(lost, 2)

    def _alternative_outcome(self, trial: Trial, feasible: bool) -> None:
        if feasible and self._phase == "others" and len(trial.cancel) > max(1, len(self.new)):
            # more tasks out than the new ones it makes room for: not a trade this
            # policy makes (it would cancel more than turning the new ones away)
            self.losses[trial] = float("inf")
            feasible = False
        if feasible and trial.step == "opportunity_cancel_new":
            # turning more new tasks away loses more: the rest of them need no solve
            self._queue = [t for t in self._queue if t.step != "opportunity_cancel_new"]
        if feasible:
            loss = self._loss(trial) + (self.swap_margin if self._phase == "others" else 0.0)
            self.losses[trial] = loss
            self.gains[trial] = gain(self.tasks, trial.cancel)
            self._options.append((trial, loss))
            if loss == 0:
                self._settle()  # every task kept, nothing lost: no better plan to look for
                return
        if not self._queue:
            self._advance()

    def _advance(self) -> None:
        """The phase's trials are spent: on to the next phase, or choose."""
        if self._phase == "keep_all":
            cheapest_cancel = min((t.priority for t in self.tasks if t.task_id != self.current), default=0)
            best = min((loss for _, loss in self._options), default=None)
            if best is not None and best < cheapest_cancel:
                self._settle()  # an interruption cheaper than any cancellation could be
                return
            self._phase = "others"
            if self._start_others():
                return
        if self._phase == "others":
            self._phase = "cancel"
            self._queue = self._cancel_steps()
            if self._queue:
                return
        self._settle()

    # -- cancel others (neither the current task nor the new ones) --------------
    def _protected(self) -> set[str]:
        return {*self.new, *([self.current] if self.current else []), *self.protected}

    def _start_others(self) -> bool:
        self._others = []
        return self._others_step()

    def _others_step(self) -> bool:
        left = [t for t in self.tasks if t.task_id not in self._others and t.task_id not in self._protected()]
        if not left:
            return False
        victim = failure_order(left)[0]
        self._why[victim.task_id] = f"lowest priority ({victim.priority}) of the tasks neither under way nor new"
        self._others.append(victim.task_id)
        self._queue = [self._cancelling(tuple(self._others), f"{victim.task_id} is cancelled to make room")]
        return True

    def _others_outcome(self, trial: Trial, feasible: bool) -> None:
        if trial.restores is not None:
            if feasible:
                self._others_best = trial
            else:
                self._why[trial.restores] = self._why.get(trial.restores, "") + "; putting it back left no plan"
            self._others_next_restore()
            return
        if feasible:
            self._others_best = trial
            by_rank = {t.task_id: k for k, t in enumerate(failure_order(self.tasks))}
            self._others_restore = sorted(trial.cancel, key=lambda t: -by_rank.get(t, 0))
            self._others_next_restore()
            return
        if not self._others_step():
            self._alternative_outcome(trial, False)  # no room even with every other task out

    def _others_next_restore(self) -> None:
        best = self._others_best
        assert best is not None
        while self._others_restore:
            task_id = self._others_restore.pop(0)
            kept = tuple(t for t in best.cancel if t != task_id)
            if kept:
                self._queue = [self._cancelling(kept, f"{task_id} put back", restores=task_id)]
                return
        final = dataclasses.replace(self._cancelling(best.cancel, ""), restores=None,
                                    reason=f"{self.cause}: {', '.join(best.cancel)} cancelled to make room "
                                           "(the lowest priority first, each tried back)")  # fmt: skip
        self._solved_as[final] = best
        if best in self._late:
            self._late[final] = self._late[best]
        self._alternative_outcome(final, True)

    # -- the slides' step 3 ------------------------------------------------------
    def _cancel_steps(self) -> list[Trial]:
        cur, new = self.current, tuple(n for n in self.new if n != self.current)
        steps: list[Trial] = []
        if cur is not None and new:
            steps.append(Trial(step="opportunity_cancel_current", cancel=(cur,), interrupt=self.running,
                               reason=f"{self.cause}: {cur} is cancelled for {', '.join(new)}"))  # fmt: skip
        # Several new tasks at once (requests of one second, a morning known in advance):
        # turned away one at a time, the lowest priority first, until a plan holds the rest,
        # rather than all of them for want of room for one.
        views = [t for t in self.tasks if t.task_id in new]
        order = [t.task_id for t in failure_order(views)] if len(views) == len(new) else list(new)
        for k in range(1, len(order) + 1):
            out = tuple(order[:k])
            steps.append(Trial(step="opportunity_cancel_new", cancel=out,
                               reason=f"{self.cause}: {', '.join(out)} cannot be fitted in and "
                                      f"{'is' if k == 1 else 'are'} cancelled"))  # fmt: skip
        return steps

    # -- choosing ----------------------------------------------------------------
    def _settle(self) -> None:
        self._queue = []
        if not self._options:
            self._start_failure()
            return
        best, loss = min(self._options, key=lambda o: (o[1], o[0].interrupt, len(o[0].cancel)))
        said = "; ".join(f"{label}: loses {v:g}" for label, v in self.losses_said().items())
        self.chosen = dataclasses.replace(best, reason=f"{best.reason} (weighed: {said})")
        self.solved = self._solved_as.get(best, best)

    # -- a failure, or nothing else worked ------------------------------------------
    def _start_failure(self) -> None:
        self._phase = "failure"
        self._queue = self._failure([])

    def _rank(self, tasks: Sequence[TaskView]) -> list[TaskView]:
        """The failure order, the task under way valued with the work it would lose."""
        work = self.interruption_cost(redo_task=True) if self.running else 0.0
        order = {t.task_id: k for k, t in enumerate(failure_order(tasks))}
        return last(sorted(tasks, key=lambda t: (t.priority + (work if t.task_id == self.current else 0),
                                                 order[t.task_id])), self.protected)  # fmt: skip


__all__ = ["Situation", "WeighedRepair", "overlaps"]
