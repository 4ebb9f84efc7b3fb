"""The chaos bench's plan (components/bench/chaos/plan.py): every run set kills every kind of peer,
the kill moments fall within the mission in order, and a submission no user layer heard is
missing unless the world was down when it was due."""

from __future__ import annotations

import random

import msgspec
import pytest

from opportune.components.bench.chaos.plan import (
    KINDS,
    Kill,
    kill_moments,
    kills_per_run,
    plan_victims,
    unheard,
)
from opportune.components.world.scenario import Scenario, Submission, find_scenario
from opportune.schemas.task import TaskRequest

REQUEST = TaskRequest(type="GoTo", owner="Grace", latest_end_s=3000, params={"room": "Lab"})


SCENARIO = find_scenario("chaos")


SUBMISSIONS = [e for e in SCENARIO.events if isinstance(e, Submission)]


def _heard(*skip: Submission) -> set[bytes]:
    return {msgspec.json.encode(e.request) for e in SUBMISSIONS if e not in skip}


# -- the plan of a chaos run --------------------------------------------------
def test_the_victims_cover_every_kind_and_repeat_with_the_seed():
    plan = plan_victims(3, 2, seed=5)
    assert len(plan) == 3 and all(len(run) == 2 for run in plan)
    assert sorted(v for run in plan for v in run) == sorted(KINDS)
    assert plan == plan_victims(3, 2, seed=5)
    assert any(plan_victims(3, 2, seed=s) != plan for s in range(6, 12))


def test_kill_moments_fall_within_the_mission_in_order():
    scenario = Scenario(
        source="x",
        description="",
        events=[Submission(at_s=t, name=f"r{t}", request=REQUEST) for t in (60, 900, 1800)],
    )
    kills = kill_moments(["task", "user", "world"], scenario, random.Random(3))
    times = [k.planned_s for k in kills]
    assert times == sorted(times) and all(90 <= t <= 1800 for t in times)
    assert sorted(k.peer for k in kills) == ["task", "user", "world"]
    again = kill_moments(["task", "user", "world"], scenario, random.Random(3))
    assert [(k.peer, k.planned_s) for k in again] == [(k.peer, k.planned_s) for k in kills]
    near = kill_moments(["task"] * 20, scenario, random.Random(4), near_requests=True)
    assert all(any(0 <= k.planned_s - at <= 8 for at in (900, 1800)) for k in near)  # not the one before 90 s


@pytest.mark.parametrize(("runs", "kills", "seed"), [(2, 2, 4242), (1, 2, 7), (3, 2, 1), (6, 1, 3), (2, 5, 9)])
def test_every_run_set_kills_every_kind_of_peer(runs, kills, seed):
    plan = plan_victims(runs, kills, seed)
    assert len(plan) == runs
    assert {v for victims in plan for v in victims} == set(KINDS)  # before: 2 runs of 2 never killed the task layer
    for victims in plan:
        assert len(victims) == len(set(victims)) >= min(kills, len(KINDS))  # no kind twice in a run


def test_asking_for_no_kills_kills_nothing():
    assert plan_victims(2, 0, 1) == [[], []]
    assert kills_per_run(2, 0, 6) == 0 and kills_per_run(2, 2, 6) == 3


def test_a_submission_nobody_heard_is_missing():
    lost = SUBMISSIONS[5]
    explained, missing = unheard(SCENARIO, _heard(lost), [], [], ended_s=10_000)
    assert explained == [] and missing == [f"{lost.name} (due at {lost.at_s} s) was never heard by a user layer"]


def test_a_submission_due_while_the_world_was_down_is_explained():
    lost = SUBMISSIONS[5]
    kill = Kill(peer="world", planned_s=lost.at_s - 5, at_s=lost.at_s - 5, back_after_s=1.0)
    log = [f"0:00 WARNING started at mission time {lost.at_s + 60} s, after the mission began: 1 earlier events ..."]
    explained, missing = unheard(SCENARIO, _heard(lost), [kill], log, ended_s=10_000)
    assert missing == [] and len(explained) == 1 and lost.name in explained[0]
    # the same loss with the world killed long before, back before the submission was due: not explained
    early = Kill(peer="world", planned_s=10, at_s=10, back_after_s=1.0)
    log = ["0:00 WARNING started at mission time 20 s, after the mission began: 0 earlier events ..."]
    assert unheard(SCENARIO, _heard(lost), [early], log, ended_s=10_000)[1] != []


def test_submissions_due_after_the_run_ended_are_not_missing():
    last = max(SUBMISSIONS, key=lambda e: e.at_s)
    assert unheard(SCENARIO, _heard(last), [], [], ended_s=last.at_s - 1) == ([], [])
