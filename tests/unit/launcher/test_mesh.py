"""The launcher's check that every pair of its peers is linked: which pairs are missing,
which peer a restart goes to, and what the error says (no Zenoh; the real mesh is
tests/integration/test_mesh.py)."""

from __future__ import annotations

from opportune.components.launcher.mesh import Gap, describe, gaps, to_restart

FOUR = {"scheduler": "r", "subtask": "r", "task": "r", "user": "r"}


def test_a_whole_mesh_has_no_gap():
    heard = {p: set(FOUR) for p in FOUR}
    assert gaps(FOUR, heard) == []


def test_a_pair_without_a_link_is_missing_at_both_ends():
    heard = {p: set(FOUR) for p in FOUR}
    heard["task"].discard("scheduler")
    heard["scheduler"].discard("task")
    assert gaps(FOUR, heard) == [Gap("scheduler", ("task",)), Gap("task", ("scheduler",))]


def test_a_peer_that_never_answered_is_not_judged_but_must_be_heard():
    heard = {p: set(FOUR) - {"user"} for p in FOUR if p != "user"}  # user answers nothing, no one hears it
    found = gaps(FOUR, heard)
    assert [g.peer for g in found] == ["scheduler", "subtask", "task"]
    assert all(g.unheard == ("user",) for g in found)


def test_only_a_namespace_s_own_peers_are_expected():
    fleet = {"fleet": "f", "r1/task": "r1", "r1/scheduler": "r1", "r2/task": "r2"}
    heard = {"fleet": {"fleet"}, "r1/task": {"r1/task", "r1/scheduler"}, "r1/scheduler": {"r1/scheduler"},
             "r2/task": {"r2/task"}}  # fmt: skip
    assert gaps(fleet, heard) == [Gap("r1/scheduler", ("r1/task",))]


def test_a_peer_whose_work_spans_every_robot_must_hear_every_peer_of_the_launch():
    """The fleet layer asks each robot's layers, a recorder of every namespace records them: alone
    in their namespace they were checked against nobody, and a fleet deaf to one robot lost its
    quotes for good. Those that said whom they hear in the other namespaces are held to all."""
    fleet = {"recorder": "f", "user": "f", "r1/task": "r1", "r1/user": "r1", "r2/task": "r2", "r2/user": "r2"}
    robots = {"r1/task": {"r1/task", "r1/user"}, "r1/user": {"r1/task", "r1/user"},
              "r2/task": {"r2/task", "r2/user"}, "r2/user": {"r2/task", "r2/user"}}  # fmt: skip
    heard = {**robots, "user": {"user", "recorder", "r1/task", "r1/user", "r2/user"},
             "recorder": {"user", "recorder", "r1/task", "r1/user", "r2/task", "r2/user"}}  # fmt: skip
    assert gaps(fleet, heard, spanning={"user", "recorder"}) == [Gap("user", ("r2/task",))]
    assert gaps(fleet, heard) == []  # a peer that did not say so is held to its own namespace only


def test_the_restart_goes_to_the_peer_most_pairs_miss():
    found = [Gap("task", ("scheduler", "user")), Gap("scheduler", ("task",)), Gap("user", ("task",))]
    kinds = {"scheduler": "scheduler", "task": "task", "user": "user"}
    assert to_restart(found, kinds) == "task"


def test_the_recorder_is_restarted_last_and_ties_go_to_the_later_peer():
    kinds = {"recorder": "recorder", "scheduler": "scheduler", "task": "task"}
    found = [Gap("recorder", ("task", "scheduler")), Gap("task", ("recorder",))]
    assert to_restart(found, kinds) == "task"  # the recorder is in more pairs, but a restart splits its file
    assert to_restart([Gap("task", ("scheduler",)), Gap("scheduler", ("task",))], kinds) == "task"
    assert to_restart([], kinds) is None


def test_the_error_names_every_pair_the_profile_and_why():
    text = describe([Gap("task", ("scheduler",)), Gap("scheduler", ("task",))], 10.2, "password")
    assert "after 10 s" in text and "'password'" in text
    assert "peer task does not hear scheduler" in text and "peer scheduler does not hear task" in text
    assert "relay nothing" in text


def test_a_heard_name_no_key_can_hold_is_left_out_not_a_crash():
    """A spanning peer answers the names of every token it holds, a foreign one's too; a ``Name``
    may hold a ``:``, a key's chunk may not, and the launch died on it (``Keys('a:b')``)."""
    from opportune.components.launcher.mesh import _label

    assert _label("r1", "task", "fleet") == "r1/task"
    assert _label("fleet", "user", "fleet") == "user"
    assert _label("a:b", "task", "fleet") is None and _label("r1", "x:y", "fleet") is None
