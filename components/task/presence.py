"""The peers below the task layer coming and going (their liveliness tokens).

- the scheduler gone: the schedule in force is kept and followed, no solve is
  sent; back: one reschedule;
- the subtask layer gone while a subtask ran: that subtask failed (a
  ``Failure`` on ``subtask_layer`` and a ``redo`` decision); nothing is
  commanded until it is back, and the subtask is planned again, unless the
  robot, back (a cut link, not a crash), shows it still running or finished.

Functions of the task layer's :class:`~.pool.Pool`; the core calls them.
"""

from __future__ import annotations

from opportune.schemas.events import Failure
from opportune.schemas.state import RobotState

from .held import Dispatched
from .pool import Pool


def on_scheduler(pool: Pool, present: bool, now: int) -> None:
    """The scheduler's token came or went.  Gone: the schedule in force is
    kept and followed; back: one reschedule, from where the robot is."""
    seen = pool.seen
    if present == seen.scheduler_present:
        return
    seen.scheduler_present = present
    if present:
        pool.changed("the scheduler is back: rescheduling")
    else:
        pool.decide("keep", "the scheduler is gone: the schedule in force is kept until one is back", now,
                    events=[])  # fmt: skip


def on_robot(pool: Pool, present: bool, now: int) -> None:
    """The subtask layer's token came or went.  Gone while a subtask ran:
    that subtask failed (its task is not over: it is done again once the
    robot is back, or cancelled by the repair policy if it no longer fits)."""
    kept, seen = pool.kept, pool.seen
    if present == seen.robot_present:
        return
    seen.robot_present = present
    if present:
        # What the task layer knows of the robot is from before it went
        # away: the reschedule waits for its first state (where it is now,
        # what it did meanwhile), or it would plan from a stale one.
        seen.state_stale = True
        pool.changed("the subtask layer is back")
        return
    if kept.running is None:
        pool.decide("keep", "the subtask layer is gone: nothing is commanded until it is back", now,
                    events=[])  # fmt: skip
        pool.changed("the subtask layer is gone")
        return
    sub = kept.running.subtask
    event = Failure(
        parameter="subtask_layer",
        scope="specific",
        task_id=sub.task_id,
        t_s=now,
        detail=f"the subtask layer stopped while {sub.id} ran",
        tasks=[sub.task_id],
    )
    pool.out.events.append(event)
    pool.phase.waiting.causes.append(event)  # it wants its reschedule
    kept.running = None  # not done: it stays pending, and the reschedule plans it again
    kept.orphan = sub  # unless the robot, back, shows it running or finished (a link cut)
    pool.set_entries([e for e in kept.schedule.entries if e.subtask_id != sub.id])
    pool.decide("redo", f"{event.detail}: {sub.id} is done again once the robot is back", now,
                task_id=sub.task_id, subtask_id=sub.id, step="specific_repair", events=[event])  # fmt: skip
    pool.changed(event.detail)


def reclaim(pool: Pool, state: RobotState, now: int) -> None:
    """The subtask that ran when the subtask layer went away (a link cut, not
    a crash): if the robot, back, still runs it or has just finished it,
    that is taken as it is rather than done again."""
    kept = pool.kept
    lost, kept.orphan = kept.orphan, None
    if lost is None or lost.id not in {s.id for s in pool.pending()}:
        return
    if state.running is not None and state.running.subtask_id == lost.id:
        kept.running = Dispatched(
            subtask=lost, started_s=state.running.started_at_s, expected_end_s=state.running.expected_end_s
        )
        pool.seen.unacknowledged = 0
        kept.started[lost.id] = state.running.started_at_s
        entries = [e for e in kept.schedule.entries if e.subtask_id != lost.id]
        pool.set_entries([pool.running_entry(), *entries])
        pool.set_state(kept.tasks[lost.task_id], "running", now)
        pool.changed(f"the robot still runs {lost.id}: it goes on")
    elif state.finished is not None and state.finished.subtask_id == lost.id:
        kept.started.setdefault(lost.id, state.finished.t_s)
        pool.out.notes.append(f"the robot finished {lost.id} while it was out of reach")
        pool.finished(lost, state.finished, now)
