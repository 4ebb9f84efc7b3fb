"""The independent validator (components/verify/validator.py) on the coffee pool: the optimal schedule is clean,
each single fault reported with its own code, soft windows' hard ends and lateness checked."""

from __future__ import annotations

import msgspec
import pytest

from opportune.components.domain.building import find_map
from opportune.components.domain.pool import Pool, load_pool
from opportune.components.verify.validator import Violation, validate, validate_reply
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import Optimal
from opportune.schemas.state import Path as Blocked
from opportune.schemas.state import RobotState, RunningSubtask
from opportune.schemas.task import Subtask
from tests.conftest import ROOT

MIN = 60


HOME = RobotState(location="Home")


@pytest.fixture
def office():
    return find_map("office")


COFFEE = ROOT / "deploy" / "pools" / "coffee.toml"


MAKE, DELIVER = "coffee.make", "coffee.deliver"


@pytest.fixture(scope="module")
def pool() -> Pool:
    return load_pool(COFFEE)


def entry(sub: Subtask, start_s: int, end_s: int, **changes: object) -> ScheduledSubtask:
    e = ScheduledSubtask(
        subtask_id=sub.id,
        task_id=sub.task_id,
        start_s=start_s,
        end_s=end_s,
        start_location=sub.start_location,
        end_location=sub.end_location,
        priority=sub.priority,
    )
    return msgspec.structs.replace(e, **changes) if changes else e


def by_id(pool: Pool) -> dict[str, Subtask]:
    return {s.id: s for s in pool.subtasks}


def optimal(pool: Pool) -> list[ScheduledSubtask]:
    """Make 0-480 s (Home -> CoffeeMaker 180 s + 300 s), deliver 480-780 s
    (CoffeeMaker -> Office101 240 s + 60 s): objective 10*8 + 10*13 = 210."""
    s = by_id(pool)
    return [entry(s[MAKE], 0, 480), entry(s[DELIVER], 480, 780)]


def codes(violations: list[Violation]) -> set[str]:
    return {v.code for v in violations}


def check(pool: Pool, entries: list[ScheduledSubtask], **kw: object) -> list[Violation]:
    subtasks = kw.pop("subtasks", pool.subtasks)
    state = kw.pop("state", pool.state)
    return validate(subtasks, pool.map, state, pool.now_s, entries, **kw)  # type: ignore[arg-type]


def with_field(pool: Pool, sid: str, **changes: object) -> list[Subtask]:
    return [msgspec.structs.replace(s, **changes) if s.id == sid else s for s in pool.subtasks]


def running_state(pool: Pool, sid: str, end_s: int, where: str) -> RobotState:
    run = RunningSubtask(subtask_id=sid, started_at_s=0, expected_end_s=end_s, end_location=where)
    return msgspec.structs.replace(pool.state, running=run)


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


def test_optimal_schedule_is_clean(pool: Pool) -> None:
    assert check(pool, optimal(pool), objective=210, time_unit_s=60) == []


def test_early_start_breaks_window_start(pool: Pool) -> None:
    subs = with_field(pool, MAKE, earliest_start_s=100)
    assert codes(check(pool, optimal(pool), subtasks=subs)) == {"window_start"}


def test_late_end_breaks_window_end(pool: Pool) -> None:
    subs = with_field(pool, DELIVER, latest_end_s=700)
    assert codes(check(pool, optimal(pool), subtasks=subs)) == {"window_end"}


def test_start_too_late_for_the_window(pool: Pool) -> None:
    # 480 > 500 - 60: no time left for the operation once started
    found = codes(check(pool, optimal(pool), subtasks=with_field(pool, DELIVER, latest_end_s=500)))
    assert "latest_start" in found and "window_end" in found


def test_end_too_early_for_the_window(pool: Pool) -> None:
    # 480 < 200 + 300: cannot be done by then even if started at the earliest start
    found = codes(check(pool, optimal(pool), subtasks=with_field(pool, MAKE, earliest_start_s=200)))
    assert "earliest_end" in found and "window_start" in found


def test_overlap_breaks_order(pool: Pool) -> None:
    s = by_id(pool)
    entries = [entry(s[MAKE], 0, 480), entry(s[DELIVER], 400, 780)]
    found = check(pool, entries)
    assert "order" in codes(found)
    assert any("400" in v.detail and "480" in v.detail for v in found if v.code == "order")


def test_transition_is_required_between_entries(pool: Pool) -> None:
    assert "order" in codes(check(pool, optimal(pool), transition_s=60))


def test_travel_too_short(pool: Pool) -> None:
    s = by_id(pool)
    entries = [entry(s[MAKE], 0, 480), entry(s[DELIVER], 480, 700)]  # needs 480 + 240 + 60
    assert codes(check(pool, entries)) == {"travel"}


def test_dependency_after_its_dependent(pool: Pool) -> None:
    s = by_id(pool)
    # deliver 0-240 (Home -> Office101 180 s + 60 s), then make 240-780: timing fine, order wrong
    entries = [entry(s[DELIVER], 0, 240), entry(s[MAKE], 240, 780)]
    assert codes(check(pool, entries)) == {"dependency"}


def test_cooldown_exceeded(pool: Pool) -> None:
    s = by_id(pool)
    entries = [entry(s[MAKE], 0, 480), entry(s[DELIVER], 600, 900)]  # 900 - 480 = 420 > 360
    assert codes(check(pool, entries)) == {"cooldown"}


def test_missing_subtask(pool: Pool) -> None:
    found = check(pool, optimal(pool)[:1])
    assert codes(found) == {"missing"} and found[0].subtask_id == DELIVER


def test_duplicate_subtask(pool: Pool) -> None:
    s = by_id(pool)
    entries = [*optimal(pool), entry(s[DELIVER], 780, 840)]
    found = [v for v in check(pool, entries) if v.code == "duplicate"]
    assert [v.subtask_id for v in found] == [DELIVER]


def test_unknown_subtask(pool: Pool) -> None:
    s = by_id(pool)
    extra = entry(s[DELIVER], 780, 840, subtask_id="coffee.extra")
    found = check(pool, [*optimal(pool), extra])
    assert codes(found) == {"unknown"} and found[0].subtask_id == "coffee.extra"


@pytest.mark.parametrize(
    "changes",
    [{"start_location": "Office102"}, {"end_location": "Office102"}, {"task_id": "tea"}, {"priority": 3}],
)
def test_entry_must_restate_its_subtask(pool: Pool, changes: dict[str, object]) -> None:
    s = by_id(pool)
    entries = [entry(s[MAKE], 0, 480), entry(s[DELIVER], 480, 780, **changes)]
    assert codes(check(pool, entries)) == {"mismatch"}


def test_blocked_path_makes_travel_longer(pool: Pool) -> None:
    # Office101 is then reached through Office102: CoffeeMaker -> Office101 takes 360 s
    state = msgspec.structs.replace(pool.state, blocked_paths=[Blocked(a="Office101", b="Corridor1")])
    found = check(pool, optimal(pool), state=state)
    assert codes(found) == {"travel"} and found[0].subtask_id == DELIVER


def test_blocked_path_makes_a_place_unreachable(pool: Pool) -> None:
    state = msgspec.structs.replace(pool.state, blocked_paths=[Blocked(a="Corridor1", b="Kitchen")])
    found = check(pool, optimal(pool), state=state)
    assert codes(found) == {"unreachable"}
    assert {v.subtask_id for v in found} == {MAKE, DELIVER}


def test_running_subtask_moves_the_origin(pool: Pool) -> None:
    s = by_id(pool)
    state = running_state(pool, "other.visit", 120, "Kitchen")
    assert "origin" in codes(check(pool, optimal(pool), state=state))
    # from the Kitchen at 120 s the make step still ends at 480 s (60 s + 300 s)
    late = [entry(s[MAKE], 120, 480), entry(s[DELIVER], 480, 780)]
    assert check(pool, late, state=state) == []


def test_after_a_running_subtask_the_next_starts_a_transition_later(pool: Pool) -> None:
    """The scheduler's origin is the running subtask's end plus the transition (docs/model.md);
    the validator checked the end alone, so a schedule that started at once passed."""
    s = by_id(pool)
    state = running_state(pool, "other.visit", 120, "Kitchen")
    at_once = [entry(s[MAKE], 120, 480), entry(s[DELIVER], 540, 840)]
    found = check(pool, at_once, state=state, transition_s=60)
    assert codes(found) == {"origin"} and found[0].subtask_id == MAKE
    assert "the running subtask's end 120 s + transition 60 s" in found[0].detail
    later = [entry(s[MAKE], 180, 540), entry(s[DELIVER], 600, 900)]
    assert check(pool, later, state=state, transition_s=60) == []


def test_running_dependency_and_its_cooldown(pool: Pool) -> None:
    s = by_id(pool)
    state = running_state(pool, MAKE, 480, "CoffeeMaker")
    assert check(pool, [entry(s[DELIVER], 480, 780)], state=state) == []
    assert codes(check(pool, [entry(s[DELIVER], 600, 900)], state=state)) == {"cooldown"}
    # a transition after the running subtask is owed to its dependent, and to any next subtask
    assert codes(check(pool, [entry(s[DELIVER], 480, 780)], state=state, transition_s=60)) == {"dependency", "origin"}
    # the running subtask is not scheduled again
    assert "duplicate" in codes(check(pool, optimal(pool), state=state))


def test_completed_dependency_cooldown(pool: Pool) -> None:
    s = by_id(pool)
    done = {MAKE: 100}
    assert check(pool, [entry(s[DELIVER], 100, 340)], completed=done) == []
    # a completed dependency still has to have ended before the dependent starts
    assert codes(check(pool, [entry(s[DELIVER], 0, 240)], completed=done)) == {"dependency"}
    found = check(pool, [entry(s[DELIVER], 300, 540)], completed=done)  # 540 - 100 > 360
    assert codes(found) == {"cooldown"}


def test_dependency_on_nothing(pool: Pool) -> None:
    s = by_id(pool)
    # make neither scheduled, running nor completed: deliver's dependency cannot hold
    found = codes(check(pool, [entry(s[DELIVER], 0, 240)]))
    assert found == {"missing", "dependency"}


def test_wrong_objective(pool: Pool) -> None:
    assert codes(check(pool, optimal(pool), objective=211, time_unit_s=60)) == {"objective"}
    # 10*480 + 10*780 = 12600 s is not a whole number of 11 s units
    assert codes(check(pool, optimal(pool), objective=1145, time_unit_s=11)) == {"objective"}
    assert check(pool, optimal(pool), objective=1800, time_unit_s=7) == []


def test_every_violation_is_listed(pool: Pool) -> None:
    s = by_id(pool)
    entries = [entry(s[DELIVER], 480, 700), entry(s[DELIVER], 700, 760, subtask_id="x")]
    found = codes(check(pool, entries, objective=1, time_unit_s=60))
    assert {"missing", "unknown", "dependency", "objective"} <= found


def test_validate_reply(pool: Pool) -> None:
    reply = Optimal(objective=210, time_unit_s=60, entries=optimal(pool))
    assert validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply) == []
    wrong = msgspec.structs.replace(reply, objective=200)
    assert codes(validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, wrong)) == {"objective"}
    unstated = msgspec.structs.replace(reply, objective=None)
    assert validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, unstated) == []
    empty = Optimal(objective=0, entries=[])
    assert codes(validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, empty)) == {"missing"}


def test_a_robot_that_arrives_early_waits_for_the_service_start(pool: Pool) -> None:
    # make: Home -> CoffeeMaker 180 s, then 300 s of work; a ready time of 300 s ends it at 600 s at the earliest
    ready = with_field(pool, MAKE, earliest_service_s=300)
    s = by_id(pool)
    waited = [entry(s[MAKE], 0, 600), entry(s[DELIVER], 600, 900)]
    assert check(pool, waited, subtasks=ready) == []
    served_early = check(pool, optimal(pool), subtasks=ready)
    assert codes(served_early) == {"service_early"}
    assert "600 s" in served_early[0].detail
    # the ready time counts only when it is later than the arrival: 100 s is before the robot arrives
    assert check(pool, optimal(pool), subtasks=with_field(pool, MAKE, earliest_service_s=100)) == []


def test_a_robot_that_arrives_after_the_latest_service_start_is_late(pool: Pool) -> None:
    # deliver: sets off at 480 s, arrives at Office101 at 720 s (240 s of travel)
    assert check(pool, optimal(pool), subtasks=with_field(pool, DELIVER, latest_service_s=720)) == []
    late = check(pool, optimal(pool), subtasks=with_field(pool, DELIVER, latest_service_s=719))
    assert codes(late) == {"service_late"}
    assert "arrives at 720 s" in late[0].detail
