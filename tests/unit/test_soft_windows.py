"""Soft time windows: a latest end that may be passed, at a cost per minute late.

- the MIP (both formulations) and the exact search reach the oracle's
  optimum on small pools with soft windows, and every schedule passes the
  validator (which re-derives the lateness and the objective itself);
- a soft window is passed when that costs less than keeping it, never past
  its hard end, and the reply says how late each subtask ends;
- a hot drink's cool-down stays hard under a soft window;
- the validator rejects a schedule past a hard end or with a wrong ``late_s``;
- old payloads (no soft fields) still decode; the catalog and pool files
  carry the fields.
"""

from __future__ import annotations

import random
import textwrap

import msgspec
import pytest

from opportune.components.bench.generate import PoolGenerator
from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.domain.pool import load_pool
from opportune.components.errors import InputError
from opportune.components.scheduler import plan
from opportune.components.scheduler.problem import build_problem
from opportune.components.verify.oracle import oracle
from opportune.components.verify.validator import validate
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import SolveOptions
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask, TaskRequest
from tests.conftest import solve_valid

GEN = PoolGenerator()
MIN = 60
HOME = RobotState(location="Home")


def soften(subtasks: list[Subtask], seed: int) -> list[Subtask]:
    """Make about half the tasks soft: their latest end moves much earlier (so
    keeping it is often impossible), their old latest end becomes the hard end
    (so the planted schedule still fits), at a random cost per minute late."""
    rng = random.Random(seed)
    tasks = sorted({s.task_id for s in subtasks})
    soft = {t: rng.randint(1, 5) for t in tasks if rng.random() < 0.6}
    out = []
    for s in subtasks:
        if s.task_id not in soft:
            out.append(s)
            continue
        span = s.latest_end_s - s.earliest_start_s
        early = s.earliest_start_s + max(MIN, span // 4 // MIN * MIN)
        out.append(
            msgspec.structs.replace(
                s, latest_end_s=early, late_cost_per_min=soft[s.task_id], latest_end_hard_s=s.latest_end_s
            )
        )
    return out


CASES = [(size, seed, kind) for kind in ("office", "wide") for size in (3, 4, 5, 6, 7) for seed in range(4)]


@pytest.mark.parametrize(("size", "seed", "kind"), CASES, ids=[f"{k}-{n}-{s}" for n, s, k in CASES])
def test_the_mip_and_the_search_reach_the_oracle_with_soft_windows(size, seed, kind):
    pool = GEN.pool(size, seed, kind)
    subtasks = soften(pool.subtasks, seed)
    exact = oracle(build_problem(subtasks, pool.map, pool.state, pool.now_s, SolveOptions()))
    assert exact.cost is not None, "the hard ends are the planted windows: a schedule exists"
    for options in (
        SolveOptions(time_limit_s=60),  # the exact search
        SolveOptions(time_limit_s=60, search_share=0),  # the MIP alone
        SolveOptions(time_limit_s=60, model="paper"),  # the slides' formulation
    ):
        reply = solve_valid(subtasks, pool.map, pool.state, pool.now_s, options)
        assert reply.solution_type == "optimal", options
        assert reply.objective == exact.cost, options


def test_enough_soft_cases_are_late():
    late = 0
    for size, seed, kind in CASES:
        pool = GEN.pool(size, seed, kind)
        subtasks = soften(pool.subtasks, seed)
        reply = plan(subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=60))
        late += any(e.late_s > 0 for e in reply.entries)
    assert late >= len(CASES) // 4, "the comparison should cover pools that end late"


def sub(sid, loc, window, op=1, **kw):
    return Subtask(
        id=sid,
        task_id=sid.split(".")[0],
        type="Visit",
        owner="Alice",
        start_location=loc,
        end_location=loc,
        earliest_start_s=window[0] * MIN,
        latest_end_s=window[1] * MIN,
        priority=kw.pop("priority", 1),
        operation_s=op * MIN,
        **kw,
    )


@pytest.fixture
def office():
    return find_map("office")


def test_a_soft_window_is_passed_when_that_costs_less_and_the_reply_says_by_how_much(office):
    # two 10-minute visits in the same room, both due by minute 12: one must be late
    urgent = sub("a.v", "Home", (0, 12), op=10, priority=5)
    patient = sub("b.v", "Home", (0, 12), op=10, priority=1, late_cost_per_min=1)
    reply = solve_valid([urgent, patient], office, HOME, 0)
    assert reply.solution_type == "optimal"
    ends = {e.subtask_id: (e.end_s // MIN, e.late_s // MIN) for e in reply.entries}
    assert ends == {"a.v": (10, 0), "b.v": (20, 8)}
    assert reply.objective == 5 * 10 + 1 * 20 + 1 * 1 * 8
    # hard, the same pool has no schedule at all
    hard = msgspec.structs.replace(patient, late_cost_per_min=None)
    assert plan([urgent, hard], office, HOME, 0).solution_type == "infeasible"


def test_a_soft_window_is_never_passed_beyond_its_hard_end(office):
    urgent = sub("a.v", "Home", (0, 12), op=10, priority=5)
    capped = sub("b.v", "Home", (0, 12), op=10, late_cost_per_min=1, latest_end_hard_s=18 * MIN)
    assert plan([urgent, capped], office, HOME, 0).solution_type == "infeasible"


def test_lateness_is_weighed_by_priority_and_cost(office):
    # the dearer lateness goes first, even at a lower priority
    cheap = sub("a.v", "Home", (0, 10), op=10, priority=3, late_cost_per_min=1)
    dear = sub("b.v", "Home", (0, 10), op=10, priority=1, late_cost_per_min=10)
    reply = solve_valid([cheap, dear], office, HOME, 0)
    assert [e.subtask_id for e in reply.entries] == ["b.v", "a.v"]


def test_a_hot_drinks_cool_down_stays_hard_under_a_soft_window(office):
    catalog = find_catalog()
    request = TaskRequest(
        type="DeliverDrink", owner="Alice", latest_end_s=8 * MIN, late_cost_per_min=1, params={"person": "Alice"}
    )
    make, deliver = catalog.decompose(request, "c", office)
    assert deliver.cooldown_s == 360 and deliver.late_cost_per_min == 1
    reply = solve_valid([make, deliver], office, HOME, 0)
    times = {e.subtask_id: e.end_s for e in reply.entries}
    assert times["c.deliver"] - times["c.make"] <= deliver.cooldown_s
    assert any(e.late_s > 0 for e in reply.entries), "8 minutes cannot hold a 5-minute make and the delivery"


def test_the_validator_rejects_a_schedule_past_the_hard_end_or_misreporting_lateness(office):
    capped = Subtask(id="b.v", task_id="b", type="Visit", owner="Alice", start_location="Home", end_location="Home",
                     earliest_start_s=0, latest_end_s=12 * MIN, priority=1, operation_s=10 * MIN,
                     late_cost_per_min=1, latest_end_hard_s=15 * MIN)  # fmt: skip

    def entry(end_min, late_min):
        return ScheduledSubtask(
            subtask_id="b.v",
            task_id="b",
            start_s=(end_min - 10) * MIN,
            end_s=end_min * MIN,
            start_location="Home",
            end_location="Home",
            priority=1,
            late_s=late_min * MIN,
        )

    assert validate([capped], office, HOME, 0, [entry(14, 2)]) == []
    assert "window_end" in {v.code for v in validate([capped], office, HOME, 0, [entry(16, 4)])}
    assert {v.code for v in validate([capped], office, HOME, 0, [entry(14, 0)])} == {"late"}
    # the objective counts the lateness: 14 + 1 * 2
    assert validate([capped], office, HOME, 0, [entry(14, 2)], objective=16, time_unit_s=MIN) == []
    bad = validate([capped], office, HOME, 0, [entry(14, 2)], objective=14, time_unit_s=MIN)
    assert {v.code for v in bad} == {"objective"}


def test_old_payloads_without_the_soft_fields_still_decode():
    old = {
        "id": "a.v",
        "task_id": "a",
        "type": "Visit",
        "owner": "A",
        "start_location": "Home",
        "end_location": "Home",
        "earliest_start_s": 0,
        "latest_end_s": 60,
        "priority": 1,
        "operation_s": 60,
    }
    s = msgspec.json.decode(msgspec.json.encode(old), type=Subtask)
    assert s.late_cost_per_min is None and s.latest_end_hard_s is None
    entry = {k: old[k] for k in ("task_id", "start_location", "end_location", "priority")}
    e = msgspec.convert({**entry, "subtask_id": "a.v", "start_s": 0, "end_s": 60}, ScheduledSubtask)
    assert e.late_s == 0
    r = msgspec.convert({"type": "GoTo", "owner": "A", "latest_end_s": 60}, TaskRequest)
    assert r.late_cost_per_min is None


def test_the_catalog_makes_a_type_soft_and_a_request_may_override_it(office):
    catalog = find_catalog()
    params = {"object": "Parcel", "from": "Lobby", "to": "Lab"}
    parcel = TaskRequest(type="DeliverParcel", owner="Alice", latest_end_s=900, params=params)
    subs = catalog.decompose(parcel, "p", office)
    assert {(s.late_cost_per_min, s.latest_end_hard_s) for s in subs} == {(3, 900 + 3600)}
    dearer = msgspec.structs.replace(parcel, late_cost_per_min=7, latest_end_hard_s=1200)
    assert {(s.late_cost_per_min, s.latest_end_hard_s) for s in catalog.decompose(dearer, "p", office)} == {
        (7, 1200)
    }
    goto = TaskRequest(type="GoTo", owner="Alice", latest_end_s=900, params={"room": "Lab"})
    assert catalog.decompose(goto, "g", office)[0].late_cost_per_min is None  # hard unless asked
    with pytest.raises(InputError) as caught:
        catalog.decompose(msgspec.structs.replace(goto, latest_end_hard_s=1200), "g", office)
    assert caught.value.errors[0].code == "hard_end_without_soft_window"
    with pytest.raises(InputError) as caught:
        catalog.decompose(msgspec.structs.replace(dearer, latest_end_hard_s=600), "p", office)
    assert caught.value.errors[0].code == "hard_end_before_latest_end"


def test_a_pool_file_carries_soft_windows(tmp_path):
    path = tmp_path / "soft.toml"
    path.write_text(
        textwrap.dedent(
            """
            [robot]
            location = "Home"

            [[tasks]]
            type = "GoTo"
            owner = "Alice"
            latest_end_s = 600
            late_cost_per_min = 2
            latest_end_hard_s = 1800
            params = { room = "Lab" }

            [[subtasks]]
            id = "x.v"
            task_id = "x"
            type = "Visit"
            owner = "Bob"
            start_location = "Lobby"
            end_location = "Lobby"
            earliest_start_s = 0
            latest_end_s = 600
            priority = 1
            operation_s = 60
            late_cost_per_min = 1
            """
        )
    )
    pool = load_pool(path)
    soft = {s.id: (s.late_cost_per_min, s.latest_end_hard_s) for s in pool.subtasks}
    assert soft == {"t1.visit": (2, 1800), "x.v": (1, None)}
