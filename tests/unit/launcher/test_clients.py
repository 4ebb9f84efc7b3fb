"""The clients' output (components/launcher/clients.py): ``opportune status`` says how late a soft task is expected."""

from __future__ import annotations

from opportune.components.bench.play import Played, play
from opportune.components.launcher.clients import status_lines
from opportune.components.world.scenario import find_scenario
from opportune.schemas.pool import Snapshot
from opportune.schemas.schedule import Schedule
from opportune.schemas.solve import SolveOptions
from tests.unit.cores import task_layer

OPTIONS = SolveOptions(time_limit_s=2.0, gap=0.05)


PARCEL, VIP = "t1-DeliverParcel", "t2-AttendVIP"


def parcel_late(policy: str) -> Played:
    return play(find_scenario("parcel_late"), OPTIONS, policy=policy, horizon_s=5000)


def test_the_cli_status_says_how_late():
    p = play(find_scenario("parcel_late"), OPTIONS, policy="weighed", horizon_s=200)
    pool = task_layer(p).task_pool(200)
    assert any(t.expected_late_s == 360 for t in pool.tasks)
    lines = status_lines(Snapshot(pool=pool, schedule=Schedule(robot="bench")), None)
    assert any(PARCEL in line and "expected 6 min late" in line for line in lines)


def test_the_cli_status_lists_the_rejected_requests_whole_in_times_of_day():
    from opportune.components.runtime.timeofday import MissionDay
    from opportune.schemas.common import Error
    from opportune.schemas.pool import TaskPool
    from opportune.schemas.status import RejectedRequest
    from opportune.schemas.task import TaskRequest

    asked = TaskRequest(type="Transport", owner="Ann", earliest_start_s=60, latest_end_s=1800, priority=4,
                        params={"object": "Parcel"})  # fmt: skip
    fault = Error(code="missing_parameter", detail="Transport needs parameter 'from' (location)", where="request.params")
    snap = Snapshot(pool=TaskPool(robot="r1", t_s=100), schedule=Schedule(robot="r1"),
                    rejected=[RejectedRequest(task_id="t3-Transport", t_s=90, request=asked, errors=[fault])])  # fmt: skip
    day = MissionDay(origin=1_800_000_000.0, timezone="UTC")  # mission 0:00 is 08:00 UTC
    lines = status_lines(snap, day)
    at = lines.index("rejected: 1 request (refused before the pool held them)")
    assert lines[at + 1].split() == ["t3-Transport", "rejected", "Transport", "for", "Ann,", "window", "08:01-08:30", "(mission", "1:00-30:00),", "priority", "4,", "object=Parcel", "at", "08:01", "(mission", "1:30)"]
    assert lines[at + 2].strip() == "request.params: Transport needs parameter 'from' (location) [missing_parameter]"
