"""The peers below the task layer coming and going (their liveliness tokens).

- the scheduler gone: the schedule in force is kept and followed, no solve is
  sent; back: one reschedule;
- the subtask layer gone while a subtask ran: that subtask failed (a
  ``Failure`` on ``subtask_layer`` and a ``redo`` decision); nothing is
  commanded until it is back, and the subtask is planned again, unless the
  robot, back (a cut link, not a crash), shows it still running or finished.

:class:`Presence` is mixed into :class:`~.core.TaskLayer` and works on its state.
"""

from __future__ import annotations

from opportune.schemas.events import Failure
from opportune.schemas.state import RobotState

from .held import Dispatched


class Presence:
    def on_scheduler(self, present: bool, now: int) -> None:
        """The scheduler's token came or went.  Gone: the schedule in force is
        kept and followed; back: one reschedule, from where the robot is."""
        if present == self.scheduler_present:
            return
        self.scheduler_present = present
        if present:
            self._changed("the scheduler is back: rescheduling")
        else:
            self._decide("keep", "the scheduler is gone: the schedule in force is kept until one is back", now,
                         events=[])  # fmt: skip

    def on_robot(self, present: bool, now: int) -> None:
        """The subtask layer's token came or went.  Gone while a subtask ran:
        that subtask failed (its task is not over: it is done again once the
        robot is back, or cancelled by the repair policy if it no longer fits)."""
        if present == self.robot_present:
            return
        self.robot_present = present
        if present:
            # What the task layer knows of the robot is from before it went
            # away: the reschedule waits for its first state (where it is now,
            # what it did meanwhile), or it would plan from a stale one.
            self.state_stale = True
            self._changed("the subtask layer is back")
            return
        if self.running is None:
            self._decide("keep", "the subtask layer is gone: nothing is commanded until it is back", now,
                         events=[])  # fmt: skip
            self._changed("the subtask layer is gone")
            return
        sub = self.running.subtask
        event = Failure(
            parameter="subtask_layer",
            scope="specific",
            task_id=sub.task_id,
            t_s=now,
            detail=f"the subtask layer stopped while {sub.id} ran",
            tasks=[sub.task_id],
        )
        self.out.events.append(event)
        self.causes.append(event)
        self.running = None  # not done: it stays pending, and the reschedule plans it again
        self.orphan = sub  # unless the robot, back, shows it running or finished (a link cut)
        self._set_entries([e for e in self.schedule.entries if e.subtask_id != sub.id])
        self._decide("redo", f"{event.detail}: {sub.id} is done again once the robot is back", now,
                     task_id=sub.task_id, subtask_id=sub.id, step="specific_repair", events=[event])  # fmt: skip
        self._changed(event.detail)

    def _reclaim(self, state: RobotState, now: int) -> None:
        """The subtask that ran when the subtask layer went away (a link cut, not
        a crash): if the robot, back, still runs it or has just finished it,
        that is taken as it is rather than done again."""
        lost, self.orphan = self.orphan, None
        if lost is None or lost.id not in {s.id for s in self._pending()}:
            return
        if state.running is not None and state.running.subtask_id == lost.id:
            self.running = Dispatched(
                subtask=lost, started_s=state.running.started_at_s, expected_end_s=state.running.expected_end_s
            )
            self._started[lost.id] = state.running.started_at_s
            entries = [e for e in self.schedule.entries if e.subtask_id != lost.id]
            self._set_entries([self._running_entry(), *entries])
            self._set(self.tasks[lost.task_id], "running", now)
            self._changed(f"the robot still runs {lost.id}: it goes on")
        elif state.finished is not None and state.finished.subtask_id == lost.id:
            self._started.setdefault(lost.id, state.finished.t_s)
            self.out.notes.append(f"the robot finished {lost.id} while it was out of reach")
            self._finished(lost, state.finished, now)
