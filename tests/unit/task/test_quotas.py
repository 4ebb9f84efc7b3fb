"""Quotas (issue 25, item 6) and the task layer's part in exactly once (item 3).

One client's burst of 300 submits no longer fills the pool for everyone: with a quota per
client and per owner, the burst is refused ``quota_full`` past its quota, saying whose, and
another user's task is still accepted.  A hand-off of a request id the pool holds is answered
with the task it made, also by a task layer restarted from its journal."""

from __future__ import annotations

import msgspec

from opportune.components.domain.catalog import find_catalog
from opportune.components.task.core import TaskLayer
from opportune.components.task.journal import Journal
from opportune.components.task.quotas import Quotas
from opportune.schemas.requests import Accepted, Rejected
from opportune.schemas.task import Task, TaskRequest
from tests.unit.cores import OPTIONS


def _task(office, k: int, owner: str, client: str | None, request_id: str | None = None) -> Task:
    request = TaskRequest(type="DeliverMessage", owner=owner, latest_end_s=50_000, params={"person": "Bob"})
    task_id = f"t{k}-DeliverMessage"
    subtasks = find_catalog().decompose(request, task_id, office)
    return Task(id=task_id, request=request, subtasks=subtasks, request_id=request_id, client=client)


def test_one_clients_burst_of_300_fills_its_quota_not_the_pool(office):
    layer = TaskLayer(office, "r", OPTIONS, quotas=Quotas(per_client=20, per_owner=30))
    answers = [layer.add(_task(office, k, f"o{k % 50}", "burst-client"), 0) for k in range(300)]
    accepted = [a for a in answers if isinstance(a, Accepted)]
    refused = [a for a in answers if isinstance(a, Rejected)]
    assert len(accepted) == 20 and len(refused) == 280
    assert {e.code for r in refused for e in r.errors} == {"quota_full"}
    assert "client 'burst-client' already holds 20 tasks" in refused[0].errors[0].detail
    assert "its quota is 20" in refused[0].errors[0].detail and refused[0].errors[0].where == "task.client"
    other = layer.add(_task(office, 1000, "Dana", "dana-phone"), 0)
    assert other == Accepted(task_id="t1000-DeliverMessage")  # another user is not refused pool_full


def test_an_owners_quota_counts_every_client_and_frees_when_a_task_ends(office):
    layer = TaskLayer(office, "r", OPTIONS, quotas=Quotas(per_owner=2))
    assert isinstance(layer.add(_task(office, 1, "Ann", "desk"), 0), Accepted)
    assert isinstance(layer.add(_task(office, 2, "Ann", "phone"), 0), Accepted)
    refused = layer.add(_task(office, 3, "Ann", None), 0)
    assert isinstance(refused, Rejected)
    (error,) = refused.errors
    assert error.code == "quota_full" and error.where == "task.request.owner"
    assert "owner 'Ann' already holds 2 tasks not done" in error.detail and "the quota is 2" in error.detail
    assert isinstance(layer.cancel("t1-DeliverMessage", "", 5), Accepted)  # over: it counts no more
    assert isinstance(layer.add(_task(office, 3, "Ann", None), 5), Accepted)
    assert len([h for h in layer.pool.kept.tasks.values() if h.task.request.owner == "Ann"]) == 3


def test_no_quota_by_default_the_pool_limit_alone(office):
    layer = TaskLayer(office, "r", OPTIONS, max_active=100)
    answers = [layer.add(_task(office, k, "Ann", "burst"), 0) for k in range(101)]
    assert sum(isinstance(a, Accepted) for a in answers) == 100
    assert answers[-1].errors[0].code == "pool_full"  # type: ignore[union-attr]


def test_a_request_id_the_pool_holds_is_answered_with_its_task_after_a_restart_too(office, tmp_path):
    layer = TaskLayer(office, "r", OPTIONS)
    first = _task(office, 1, "Ann", "desk", request_id="req-1")
    assert layer.add(first, 0) == Accepted(task_id="t1-DeliverMessage")
    # the user layer restarted and named the retry anew: the pool's task is the answer
    retry = msgspec.structs.replace(_task(office, 7, "Ann", "desk"), request_id="req-1")
    assert layer.add(retry, 0) == Accepted(task_id="t1-DeliverMessage")
    journal = Journal(tmp_path / "task.sqlite", 1_800_000_000.0)
    journal.save(layer.saved())
    kept = Journal(journal.path, journal.epoch).load()
    assert kept is not None
    restarted = TaskLayer(office, "r", OPTIONS)
    restarted.restore(kept, 3)
    assert restarted.add(retry, 3) == Accepted(task_id="t1-DeliverMessage")
    assert list(restarted.pool.kept.tasks) == ["t1-DeliverMessage"]
    assert restarted.pool.kept.tasks["t1-DeliverMessage"].task.client == "desk"


def test_a_fleet_counts_an_owners_and_a_clients_tasks_over_all_its_robots(office):
    from opportune.components.fleet.core import Fleet
    from opportune.components.user.core import Faults
    from opportune.schemas.status import TaskStatus

    fleet = Fleet(["r1", "r2"], find_catalog(), office, quotas=Quotas(per_owner=2, per_client=3))
    request = TaskRequest(type="GoTo", owner="Ann", latest_end_s=50_000, params={"room": "Lab"})
    placed = []
    for robot in ("r1", "r2"):
        task_id, task = fleet.new_task(request, 0, client="desk")
        assert not isinstance(task, Faults)
        fleet.assigned(task_id, robot, f"t1-{robot}", [], 0)  # one on each robot: two in the fleet
        placed.append(task_id)
    _, refused = fleet.new_task(request, 0, client="desk")
    assert isinstance(refused, Faults) and refused[0].code == "quota_full"
    assert "owner 'Ann' already holds 2 tasks not done in this fleet" in refused[0].detail
    other = msgspec.structs.replace(request, owner="Bob")
    assert not isinstance(fleet.new_task(other, 0, client="desk")[1], Faults)  # the client's third
    _, refused = fleet.new_task(msgspec.structs.replace(request, owner="Cy"), 0, client="desk")
    assert isinstance(refused, Faults) and "client 'desk' already holds 3 tasks not done in this fleet" in refused[0].detail
    fleet.on_status("r1", TaskStatus(task_id="t1-r1", state="done", t_s=5), 5)  # one over: room again
    assert not isinstance(fleet.new_task(request, 5, client="phone")[1], Faults)
