"""Nav2's goal statuses told apart: ours, superseded, someone else's."""

from __future__ import annotations

from opportune.components.ros2.goals import (
    ABORTED,
    EXECUTING,
    SUCCEEDED,
    Ended,
    GoalBook,
    GoalSeen,
    Heard,
    Started,
    status_name,
)


def test_a_goal_accepted_before_our_send_is_not_ours():
    book = GoalBook(slack_s=2.0)
    book.sent(1, ros_s=100.0)
    changes = book.seen([GoalSeen("a" * 32, EXECUTING, 90.0)])  # someone's, from before
    assert changes == [Heard("a" * 32, EXECUTING, None)] and book.waiting_since() == 100.0
    changes = book.seen([GoalSeen("a" * 32, EXECUTING, 90.0), GoalSeen("b" * 32, EXECUTING, 99.0)])
    assert Started(1, "b" * 32) in changes and book.uuid_of(1) == "b" * 32 and book.waiting_since() is None


def test_only_changes_are_told_and_a_superseded_goal_ends_silently():
    book = GoalBook()
    book.sent(1, ros_s=0.0)
    book.seen([GoalSeen("1" * 32, EXECUTING, 0.5)])
    assert book.seen([GoalSeen("1" * 32, EXECUTING, 0.5)]) == []  # the same array again
    book.sent(2, ros_s=1.0)
    changes = book.seen([GoalSeen("1" * 32, ABORTED, 0.5), GoalSeen("2" * 32, EXECUTING, 1.2)])
    assert not [c for c in changes if isinstance(c, Ended)]  # the first was ours, and replaced
    assert book.seen([GoalSeen("2" * 32, SUCCEEDED, 1.2)])[-1] == Ended(2, "2" * 32, SUCCEEDED)


def test_through_the_action_the_uuid_is_known_at_once():
    book = GoalBook()
    book.sent(1, ros_s=0.0, uuid="c" * 32)
    assert book.cancel(1) == "c" * 32
    assert book.seen([GoalSeen("c" * 32, EXECUTING, 0.0)])[1] == Started(1, "c" * 32)
    assert status_name(ABORTED) == "ABORTED" and status_name(42) == "status 42"
