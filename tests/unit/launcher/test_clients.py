"""The clients' output (components/launcher/clients.py): ``opportune status`` says how late a soft task is expected."""

from __future__ import annotations

from opportune.components.bench.play import Played, play
from opportune.components.launcher.clients import status_lines
from opportune.components.world.scenario import find_scenario
from opportune.schemas.pool import Snapshot
from opportune.schemas.schedule import Schedule
from opportune.schemas.solve import SolveOptions

OPTIONS = SolveOptions(time_limit_s=2.0, gap=0.05)


PARCEL, VIP = "t1-DeliverParcel", "t2-AttendVIP"


def parcel_late(policy: str) -> Played:
    return play(find_scenario("parcel_late"), OPTIONS, policy=policy, horizon_s=5000)


def test_the_cli_status_says_how_late():
    p = play(find_scenario("parcel_late"), OPTIONS, policy="weighed", horizon_s=200)
    pool = p.task.task_pool(200)
    assert any(t.expected_late_s == 360 for t in pool.tasks)
    lines = status_lines(Snapshot(pool=pool, schedule=Schedule(robot="bench")), None)
    assert any(PARCEL in line and "expected 6 min late" in line for line in lines)
