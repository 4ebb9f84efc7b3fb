"""The dashboard layer's glue on the mock link (components/layer/testing.py): no processes, no network.

What is checked is how it asks: through the link's queriers, on its roles,
never waiting on the main loop; a web thread's ask is answered back through
its ``done``; a snapshot is asked when the token of whoever holds the pool
is seen, and lands on the board."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import msgspec
import pytest
import zenoh

from opportune.components.dashboard.layer import Dashboard, page_clock  # noqa: E402
from opportune.components.layer.testing import FakeSample, MockLayer  # noqa: E402
from opportune.schemas.codec import decode  # noqa: E402
from opportune.schemas.common import Error  # noqa: E402
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool  # noqa: E402
from opportune.schemas.requests import (  # noqa: E402
    Accepted,
    Cancel,
    GetHistory,
    GetSnapshot,
    History,
    Rejected,
    Submit,
    UserReply,
)
from opportune.schemas.schedule import Schedule  # noqa: E402
from opportune.schemas.state import RobotState  # noqa: E402
from opportune.schemas.status import RejectedRequest  # noqa: E402
from opportune.schemas.task import Subtask, Task, TaskRequest  # noqa: E402

pytest.importorskip("litestar", reason="pip install 'opportune[dashboard]'")


REQUEST = TaskRequest(type="GoTo", owner="Ann", latest_end_s=900, params={"room": "Lab"})


def _config(**more: Any) -> dict[str, Any]:
    return {"robot": "r7", "name": "dashboard", "http_port": 0, "announce": False, **more}


@pytest.fixture
def board() -> Iterator[MockLayer]:
    with MockLayer(Dashboard, _config(), now_s=30) as mock:
        mock.run()  # started
        yield mock


def _token(mock: MockLayer, key: str, present: bool = True) -> None:
    sample = FakeSample(key, b"")
    sample.kind = zenoh.SampleKind.PUT if present else zenoh.SampleKind.DELETE
    for watcher in mock.session.watchers:
        watcher.callback(sample)  # type: ignore[misc]


def _snapshot(robot: str, task_id: str) -> Snapshot:
    visit = Subtask(id=f"{task_id}.visit", task_id=task_id, type="Visit", owner="Ann", start_location="Lab",
                    end_location="Lab", earliest_start_s=0, latest_end_s=900, priority=5, operation_s=60)  # fmt: skip
    pool = TaskPool(robot=robot, t_s=30, tasks=[PooledTask(task=Task(id=task_id, request=REQUEST, subtasks=[visit]),
                                                           state="scheduled")])  # fmt: skip
    return Snapshot(pool=pool, schedule=Schedule(robot=robot), state=RobotState(robot=robot, t_s=30, location="Lab"))


def test_a_task_layer_seen_is_asked_for_its_snapshot_which_the_board_takes(board: MockLayer) -> None:
    _token(board, "opportune/r7/alive/user")  # not the pool's holder: no snapshot, but its refused requests
    board.run()
    (history,) = board.session.asked
    assert history.key == "opportune/r7/srv/user" and decode(history.payload, GetHistory) == GetHistory()
    refused = TaskRequest(type="Transport", owner="Bob", earliest_start_s=60, latest_end_s=900, params={"object": "Box"})
    fault = Error(code="missing_parameter", detail="Transport needs parameter 'from'", where="request.params")
    board.answer(history, History(rejected=[RejectedRequest(task_id="t2-Transport", t_s=20, request=refused,
                                                            errors=[fault])]))  # fmt: skip
    board.run()
    row = board.layer.view().tasks[0]
    assert (row.id, row.type, row.owner, row.state, row.earliest_start_s, row.latest_end_s, row.params, row.errors) == (
        "t2-Transport", "Transport", "Bob", "rejected", 60, 900, {"object": "Box"}, [fault])
    _token(board, "opportune/r7/alive/task")
    board.run()
    asked = board.session.asked[-1]
    assert asked.key == "opportune/r7/srv/pool" and decode(asked.payload, GetSnapshot) == GetSnapshot()
    board.answer(asked, _snapshot("r7", "t1-GoTo"))
    board.run()
    view = board.layer.view()
    assert [(t.id, t.state) for t in view.tasks] == [("t2-Transport", "rejected"), ("t1-GoTo", "scheduled")]
    assert view.robots[0].live.location == "Lab" and view.robots[0].live.peers == ["task", "user"]


def test_a_submit_from_a_web_thread_is_asked_on_srv_user_and_answered_through_done(board: MockLayer) -> None:
    got: list[UserReply] = []
    answered = threading.Event()

    def done(reply: UserReply) -> None:
        got.append(reply)
        answered.set()

    web = threading.Thread(target=board.layer.submit, args=(REQUEST, done))
    web.start()
    web.join(timeout=5)
    assert not web.is_alive(), "the web thread waited on the ask"
    (asked,) = board.session.asked
    assert asked.key == "opportune/r7/srv/user" and decode(asked.payload, Submit) == Submit(request=REQUEST, client="dashboard")
    board.run(ticks=3)  # the main loop goes on meanwhile; nothing answered yet
    assert got == []
    board.answer(asked, Accepted(task_id="t2-GoTo"))
    board.run()
    assert answered.wait(5) and got == [Accepted(task_id="t2-GoTo")]


def test_an_ask_nobody_answers_comes_back_as_the_wires_refusal(board: MockLayer) -> None:
    got: list[UserReply] = []
    board.layer.submit(REQUEST, got.append)
    board.expire(board.session.asked[0])
    board.run()
    (reply,) = got
    assert isinstance(reply, Rejected) and reply.errors[0].code == "no_answer"
    assert reply.errors[0].where == "opportune/r7/srv/user"
    # the user layer's own error reply is passed on as it came
    board.layer.submit(REQUEST, got.append)
    board.answer(board.session.asked[1], Error(code="internal_error", detail="a bug", where="srv/user"), error=True)
    board.run()
    assert got[1] == Rejected(errors=[Error(code="internal_error", detail="a bug", where="srv/user")])


def test_a_cancel_of_a_task_the_board_never_heard_of_is_refused_without_asking(board: MockLayer) -> None:
    got: list[UserReply] = []
    board.layer.cancel("t9-GoTo", "no longer", got.append)
    assert board.session.asked == []
    (reply,) = got
    assert isinstance(reply, Rejected) and reply.errors[0].code == "unknown_task"
    # one it knows is asked of the user layer, reason and all
    _token(board, "opportune/r7/alive/task")
    board.run()
    board.answer(board.session.asked[0], _snapshot("r7", "t1-GoTo"))
    board.run()
    board.layer.cancel("t1-GoTo", "no longer", got.append)
    asked = board.session.asked[-1]
    assert asked.key == "opportune/r7/srv/user"
    assert decode(asked.payload, Cancel) == Cancel(task_id="t1-GoTo", reason="no longer")


def test_a_fleet_dashboard_asks_each_robot_on_a_role_of_its_own() -> None:
    keys = {role: f"opportune/*/data/{p}" for role, p in
            [("pool", "pool"), ("schedule", "schedule"), ("state", "state"), ("pose", "nav/pose"),
             ("events", "events"), ("decisions", "decisions"), ("world", "world")]}  # fmt: skip
    config = _config(robot="fleet", robots=["r1", "r2"], keys={**keys, "alive": "opportune/*/alive/*"})
    with MockLayer(Dashboard, config, now_s=30) as fleet:
        roles = fleet.config.roles()  # type: ignore[attr-defined]
        assert {r: k for r, (_, k) in roles.items() if r.endswith("snapshot")} == {
            "snapshot": "opportune/fleet/srv/pool", "r1.snapshot": "opportune/r1/srv/pool", "r2.snapshot": "opportune/r2/srv/pool",
        }  # fmt: skip
        assert not any(k.endswith("srv/tasks") for _, k in roles.values())  # it may only read pools
        fleet.run()
        _token(fleet, "opportune/r2/alive/task")
        _token(fleet, "opportune/fleet/alive/user")  # the fleet layer: its own snapshot
        fleet.run()
        assert [a.key for a in fleet.session.asked] == [
            "opportune/r2/srv/pool", "opportune/fleet/srv/pool", "opportune/fleet/srv/user"]  # and its refused
        fleet.answer(fleet.session.asked[0], _snapshot("r2", "t4-GoTo"))
        fleet.run()
        view = fleet.layer.view()
        assert [r.name for r in view.robots] == ["r1", "r2"] and view.robots[1].live.location == "Lab"
        assert view.tasks == []  # a robot's own ids are not the fleet's rows
        # what the pool role hears on a wildcard key is said to be that robot's
        sample = FakeSample("opportune/r1/data/state", msgspec.json.encode(RobotState(robot="r1", location="Home")))
        fleet.session.subscribers["opportune/*/data/state"].callback(sample)  # type: ignore[misc]
        fleet.run()
        assert fleet.layer.view().robots[0].live.location == "Home"


def test_the_page_clock_takes_a_stated_start_as_an_iso_time_in_its_zone():
    # what `opportune dashboard` hands its layer from the launcher's answer: mission 0 as ISO 8601
    clock = page_clock(1_800_000_000.0, 1.0, "Europe/Madrid", "2027-01-15T09:00:00+01:00")
    assert clock.day_start_s == 9 * 3600 and clock.origin == 1_800_000_000.0
    assert page_clock(1_800_000_000.0, 1.0, "UTC", "").day_start_s == 8 * 3600  # no start stated: the epoch's time
