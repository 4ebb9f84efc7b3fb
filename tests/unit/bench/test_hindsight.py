"""The hindsight bound (components/bench/hindsight.py): every request known from the
start, none started before its arrival, the world's hindrances lifted; on a tiny
morning whose bound is known."""

from __future__ import annotations

from opportune.components.bench.hindsight import (
    HINDRANCES,
    HINDSIGHT_POLICY,
    bound,
    done_names,
    flattened,
    foreknown,
    share,
)
from opportune.components.bench.mornings import morning
from opportune.components.bench.play import measure, play
from opportune.components.world.scenario import Cancellation, Change, Scenario, Submission
from opportune.schemas.solve import SolveOptions
from opportune.schemas.task import TaskRequest
from opportune.schemas.world import BlockPath, ObjectLost, PersonSeen, UnblockPath, VipArrives, VipLeaves

# Home -> Reception 240 s, Home -> Office103 300 s, Reception -> Office103 420 s; a visit 60 s.
# A (priority 1) arrives at 0, to be done by 6:40 at the Reception; B (priority 3) arrives at
# 1:40, at Office103 by 8:40.  Both cannot be done: A then B ends at 5:00 + 8:00 past B's end,
# B then A at 7:40 at the earliest, past A's.  The best is B alone: 3 of 4, a bound of 0.75.
TWO_GOTOS = Scenario(source="two gotos", description="", events=[
    Submission(at_s=0, name="a", request=TaskRequest(type="GoTo", owner="Alice", earliest_start_s=0,
                                                     latest_end_s=400, priority=1, params={"room": "Reception"})),
    Submission(at_s=100, name="b", request=TaskRequest(type="GoTo", owner="Bob", earliest_start_s=100,
                                                       latest_end_s=520, priority=3, params={"room": "Office103"})),
])  # fmt: skip
FAST = SolveOptions(time_limit_s=2.0, gap=0.01)


def test_the_bound_of_a_tiny_morning_is_the_best_choice_known_in_advance():
    b = bound(TWO_GOTOS, FAST)
    assert b.weighted_done == 0.75 and b.done == 1 and b.chosen == ("b",)
    played = play(foreknown(TWO_GOTOS), FAST, policy=HINDSIGHT_POLICY)
    final = played.final()
    assert final[played.names["b"]].state == "done" and final[played.names["a"]].state != "done"
    (run,) = [r for r in played.runs if r.task_id == played.names["b"]]
    assert run.start_s >= 100  # not before its arrival, though known from the start


def test_every_request_is_known_at_0_never_starting_before_it_arrived():
    m = morning(5)
    known = foreknown(m)
    cancelled = {e.name for e in m.events if isinstance(e, Cancellation)}
    arrivals = {e.name: e for e in m.events if isinstance(e, Submission)}
    subs = [e for e in known.events if isinstance(e, Submission)]
    assert subs and all(e.at_s == 0 for e in subs)
    assert cancelled and {e.name for e in subs} <= set(arrivals)
    assert all(e.request.earliest_start_s >= arrivals[e.name].at_s for e in subs)
    cancels = {e.name: e.at_s for e in m.events if isinstance(e, Cancellation)}
    for e in subs:  # a request its owner cancels: known to end at the cancel, so done before it or never
        assert e.request.latest_end_s == min(arrivals[e.name].request.latest_end_s, cancels.get(e.name, 10**9))
    assert set(arrivals) - {e.name for e in subs} <= cancelled
    assert not any(isinstance(e, Cancellation) for e in known.events)
    others = [e for e in m.events if not isinstance(e, Submission | Cancellation)]
    kept = [e for e in others if isinstance(e.change, VipArrives | VipLeaves)]
    assert kept and [e for e in known.events if not isinstance(e, Submission)] == kept  # VIPs at their own times


def test_the_hindrances_known_in_advance_are_lifted():
    # morning 5 has a blocked path, a theft or a person met: none of them is in the
    # hindsight morning (a relaxation: the bound is an upper limit of the real morning's)
    m = morning(5)
    hindrances = [e for e in m.events if isinstance(e, Change) and isinstance(e.change, HINDRANCES)]
    assert any(isinstance(e.change, BlockPath) for e in hindrances)
    assert not any(isinstance(e, Change) and isinstance(e.change, HINDRANCES) for e in foreknown(m).events)
    assert set(HINDRANCES) == {BlockPath, UnblockPath, ObjectLost, PersonSeen}


def test_a_policys_share_of_the_bound():
    b = bound(TWO_GOTOS, FAST)
    m = measure(play(TWO_GOTOS, FAST, policy="slides"))
    assert share(m, b) == m.weighted_done / 0.75


def test_a_set_done_online_is_a_start_and_the_share_stays_of_every_request():
    # Started from A alone (what a policy that took A got done), B is tried in and A
    # cannot stay: the bound is still B alone, of both requests' priorities.
    online = play(TWO_GOTOS, FAST, policy="slides")
    b = bound(TWO_GOTOS, FAST, done_online=[frozenset({"a"}), done_names(online)])
    assert b.weighted_done == 0.75 and b.chosen == ("b",) and b.plays >= 3
    only_a = bound(Scenario(source="a", description="", events=TWO_GOTOS.events[:1]), FAST)
    assert only_a.weighted_done == 1.0


def test_what_a_policy_achieved_online_is_a_floor_of_the_bound():
    b = bound(TWO_GOTOS, FAST, achieved=[0.9])  # (as if a policy had done more: its run is knowable too)
    assert b.weighted_done == 0.9 and b.searched == 0.75 and b.done == -1
    assert bound(TWO_GOTOS, FAST, achieved=[0.25]).weighted_done == 0.75


def test_flattened_the_bound_counts_tasks():
    # every priority 1: A and B weigh the same, and one of two done is a share of 0.5
    flat = flattened(TWO_GOTOS)
    assert all(e.request.priority == 1 for e in flat.events if isinstance(e, Submission))
    b = bound(flat, FAST)
    assert b.weighted_done == 0.5 and b.done == 1 and b.share_done == 0.5 and b.requests == 2
