"""The task pool (components/task/pool.py): its settings and the state values, nothing
more; and each task's own reason (issue 26): a task's status says why *that* task is
where it is, never the whole repair's story."""

from __future__ import annotations

from opportune.components.bench.play import Played, play
from opportune.components.domain.catalog import find_catalog
from opportune.components.task.core import TaskLayer
from opportune.components.task.held import Held, Idle, Kept, Repairing, Seen, Solving
from opportune.components.world.scenario import find_scenario
from opportune.schemas.solve import SolveOptions
from opportune.schemas.task import Task, TaskRequest
from tests.unit.cores import COFFEE, NOTE, World

OPTIONS = SolveOptions(time_limit_s=2.0, gap=0.05)


def test_the_pool_holds_its_settings_and_the_state_values_only(office):
    """Whatever the core does, its state is the durable value, what it has seen below,
    the monitor, its phase and the outbox; the layer holds the pool alone."""
    world = World(office)
    world.submit(COFFEE)
    world.submit(NOTE)
    world.run(600)
    pool = world.task.pool
    assert isinstance(pool.kept, Kept) and isinstance(pool.seen, Seen)
    assert isinstance(pool.phase, Idle | Solving | Repairing)
    assert set(vars(world.task)) == {"pool"}
    assert set(vars(pool)) == {"map", "robot", "options", "max_active", "policy", "quotas", "kept", "seen", "monitor",
                               "phase", "out"}  # fmt: skip


def test_the_task_layer_has_no_property_forwarding_to_its_pool():
    """What the core holds is read where it lives (``layer.pool.kept.tasks``), not through
    properties of the layer that only pass it on."""
    assert [name for name, value in vars(TaskLayer).items() if isinstance(value, property)] == []


# -- each task's own reason ----------------------------------------------------------
def played(name: str, policy: str = "slides") -> Played:
    return play(find_scenario(name), OPTIONS, policy=policy, horizon_s=8000)


def reasons(p: Played, task_id: str) -> list[str]:
    return [s.reason for s in p.statuses if s.task_id == task_id]


def test_a_timeout_that_cancels_one_task_among_several_tells_each_task_only_its_own():
    p = played("timeout_among_several")
    final = p.final()
    trip = final["t2-GoTo"]
    assert trip.state == "cancelled"
    assert trip.reason == ("t2-GoTo.visit is past its expected end: no plan holds every task; "
                           "t2-GoTo is cancelled: lowest priority (1)")  # fmt: skip
    moved = "moved by the repair of: t2-GoTo.visit is past its expected end"
    for other in ("t3-DeliverMessage", "t4-GoTo", "t5-GoTo"):  # the repair moved them earlier
        assert final[other].state == "done", other
        assert final[other].reason == moved, (other, final[other].reason)
    # never, at any moment, the cancellation of another task, nor the repair's reasoning
    for task_id in ("t1-DeliverMessage", "t3-DeliverMessage", "t4-GoTo", "t5-GoTo"):
        said = reasons(p, task_id)
        assert not [r for r in said if "cancelled" in r or "no plan" in r or "t2-GoTo is" in r], (task_id, said)
    # done before the repair: untouched by it, it keeps how it ended
    assert final["t1-DeliverMessage"].state == "done" and set(reasons(p, "t1-DeliverMessage")) == {""}


def test_a_task_the_repair_interrupts_keeps_that_reason_and_is_not_told_it_was_moved():
    p = played("coffee_vip_first")
    said = reasons(p, "t1-DeliverThermos")
    assert said[-1] == "t2-AttendVIP added: the current subtask of t1-DeliverThermos is interrupted and redone later"
    assert not any(r.startswith("moved by") for r in said)
    assert set(reasons(p, "t2-AttendVIP")) == {""}  # the VIP's task, fitted in: nothing to explain


def test_a_task_done_past_its_soft_window_keeps_how_late_it_ended():
    p = played("parcel_late")
    parcel = p.final()["t1-DeliverParcel"]
    assert parcel.state == "done" and parcel.reason == "done 6 min late"
    weighed = played("parcel_late", "weighed").final()["t1-DeliverParcel"]
    # the weighed policy's own decision (done late rather than cancelled), then how it ended
    assert weighed.state == "done" and weighed.reason.startswith("t2-AttendVIP added: t1-DeliverParcel is done 6 min")
    assert weighed.reason.endswith("; done 6 min late")


def test_a_task_a_reschedule_does_not_move_keeps_its_reason(office):
    """A move under the scheduler's time unit is rounding: nothing is written."""
    layer = TaskLayer(office, "r", OPTIONS)
    pool = layer.pool
    request = TaskRequest(type="GoTo", owner="Ann", latest_end_s=3000, params={"room": "Lab"})
    task = Task(id="t1-GoTo", request=request, subtasks=find_catalog().decompose(request, "t1-GoTo", office))
    pool.kept.tasks["t1-GoTo"] = Held(task=task, state="scheduled", expected_start_s=100, expected_end_s=600,
                                      reason="its own")  # fmt: skip
    pool.kept.tasks["t1-GoTo"].expected_end_s = 600 + OPTIONS.time_unit_s - 1
    pool.moved({"t1-GoTo": (100, 600)}, "path A-B blocked", 50)
    assert pool.kept.tasks["t1-GoTo"].reason == "its own"
    pool.kept.tasks["t1-GoTo"].expected_end_s = 600 + OPTIONS.time_unit_s
    pool.moved({"t1-GoTo": (100, 600)}, "path A-B blocked", 50)
    assert pool.kept.tasks["t1-GoTo"].reason == "moved by the repair of: path A-B blocked"
