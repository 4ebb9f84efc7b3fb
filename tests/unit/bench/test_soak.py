"""The soak's pure parts (components/bench/soak/): the plan of days, who holds a fleet task,
what /proc says of a process."""

from __future__ import annotations

import os

from opportune.components.bench.soak.holders import Holders
from opportune.components.bench.soak.plan import DAY_S, SURE_AT_S, SoakKill, soak_plan
from opportune.components.bench.soak.probe import parse_status, usage
from opportune.components.bench.soak.report import FLAT, peer_figures
from opportune.components.bench.soak.run import Sample, SoakResult
from opportune.components.world.scenario import Cancellation, Submission
from opportune.schemas.fleet import Assignment
from opportune.schemas.pool import PooledTask, TaskPool
from opportune.schemas.task import Subtask, Task, TaskRequest


def test_a_soak_is_mornings_one_after_another_the_same_for_a_seed() -> None:
    plan = soak_plan(3, seed=7, victims=["user", "r1/task"], kills_per_day=2)
    assert plan == soak_plan(3, seed=7, victims=["user", "r1/task"], kills_per_day=2)
    days = {e.at_s // DAY_S for e in plan.scenario.events}
    assert days == {0, 1, 2}
    for e in plan.scenario.events:
        if isinstance(e, Submission):  # each request's window moved with its day
            day = e.at_s // DAY_S
            assert e.request.latest_end_s > e.at_s and e.request.latest_end_s // DAY_S in (day, day + 1)
            assert e.name.startswith(f"d{day + 1}-")
    names = {e.name for e in plan.scenario.events if isinstance(e, Submission)}
    assert len(names) == plan.scenario.requests  # unique over the days
    cancels = [e for e in plan.scenario.events if isinstance(e, Cancellation)]
    assert all(c.name in names for c in cancels)
    drawn = soak_plan(3, seed=7, victims=["user", "r1/task"], kills_per_day=2, sure=())
    assert len(drawn.kills) == 6 and all(k.peer in ("user", "r1/task") for k in drawn.kills)
    assert [k.at_s // DAY_S for k in drawn.kills] == [0, 0, 1, 1, 2, 2]
    assert sorted(plan.kills, key=str) == sorted([*drawn.kills, SoakKill(at_s=DAY_S + SURE_AT_S, peer="user")], key=str)
    assert [k.at_s for k in plan.kills] == sorted(k.at_s for k in plan.kills)
    assert plan.full_disk is not None and plan.full_disk[0] // DAY_S == 1  # the middle day
    assert soak_plan(1, seed=7, victims=[], full_disk=False).full_disk is None


def test_the_fleet_layer_is_killed_once_whatever_the_draw() -> None:
    plan = soak_plan(2, seed=3, victims=["user", "r1/task", "r2/task"], kills_per_day=0)
    assert plan.kills == [SoakKill(at_s=DAY_S + SURE_AT_S, peer="user")]
    assert soak_plan(1, seed=1, victims=["user"], kills_per_day=0).kills == [SoakKill(at_s=SURE_AT_S, peer="user")]
    assert soak_plan(2, seed=1, victims=["r1/task"], kills_per_day=0).kills == []  # spared (--spare user)
    plan = soak_plan(7, seed=12458, victims=["user", "recorder", "r1/task"])
    assert [k for k in plan.kills if k.peer == "user" and k.at_s == DAY_S + SURE_AT_S]


def _pool(robot: str, t: int, *held: tuple[str, str]) -> TaskPool:
    def task(i: str) -> Task:
        r = TaskRequest(type="GoTo", owner="Ann", latest_end_s=3600, params={"room": "Lab"})
        s = Subtask(id=f"{i}.visit", task_id=i, type="Visit", owner="Ann", start_location="Lab", earliest_start_s=0,
                    end_location="Lab", latest_end_s=3600, operation_s=60, priority=5)  # fmt: skip
        return Task(id=i, request=r, subtasks=[s])

    return TaskPool(robot=robot, t_s=t, tasks=[PooledTask(task=task(i), state=s) for i, s in held])  # type: ignore[arg-type]


def _assign(t: int, fid: str, robot: str, rid: str, action: str = "assign") -> Assignment:
    r = TaskRequest(type="GoTo", owner="Ann", latest_end_s=3600, params={"room": "Lab"})
    return Assignment(t_s=t, action=action, task_id=fid, policy="cost", request=r, robot=robot, robot_task_id=rid)  # type: ignore[arg-type]


def test_a_fleet_task_in_two_robots_pools_at_once_is_held_twice() -> None:
    h = Holders()
    h.assignment(_assign(10, "f1", "r1", "t1"))
    h.pool("r1", _pool("r1", 11, ("t1", "scheduled")))
    h.assignment(_assign(20, "f1", "r2", "t7", action="move"))
    h.pool("r1", _pool("r1", 21, ("t1", "cancelled")))  # r1 let it go first
    h.pool("r2", _pool("r2", 22, ("t7", "scheduled")))
    assert h.twice == []
    h.assignment(_assign(30, "f2", "r1", "t2"))
    h.pool("r1", _pool("r1", 31, ("t2", "running")))
    h.assignment(_assign(40, "f2", "r2", "t8", action="move"))
    h.pool("r2", _pool("r2", 41, ("t7", "done"), ("t8", "scheduled")))  # r1 still runs it
    assert h.twice == ["f2 held by r1, r2 at 41 s"]
    h.pool("r2", _pool("r2", 42, ("t7", "done"), ("t8", "running")))
    assert len(h.twice) == 1  # said once


def test_what_proc_says_of_a_process() -> None:
    assert parse_status("Name:\tpython\nVmRSS:\t  123456 kB\nThreads:\t7\n") == (123456, 7)
    me = usage(os.getpid())
    assert me is not None and me.rss_kib > 1000 and me.threads >= 1 and me.open_files >= 3
    assert usage(2**22 + 12345) is None  # above pid_max: no such process


def test_the_level_is_the_median_of_two_hours_so_a_restart_then_is_no_growth() -> None:
    plan = soak_plan(2, seed=1, victims=[], full_disk=False)
    result = SoakResult(plan=plan, robots=1, speed=1200)

    def at(mission_s: int, rss_kib: int, threads: int = 12) -> Sample:
        return Sample(wall_s=0, mission_s=mission_s, peers={"r1/scheduler": (rss_kib, 60, threads)},
                      recordings=0, recording_files=0, journal=0, free=0)  # fmt: skip

    levels = [76_000, 9_900, 76_000, 76_500, 76_200]  # the second sample: the peer was killed and starting
    result.samples = [at(3600, 20_000), *(at(DAY_S + 1200 * k, rss) for k, rss in enumerate(levels))]
    result.samples.append(at(DAY_S + 5 * 3600, 76_800, threads=36))  # a burst of Zenoh's threads after a reconnect
    f = peer_figures(result)["r1/scheduler"]
    assert f["rss_mib_level"] == round(76_000 / 1024, 1) and f["rss_growth"] == round(76_800 / 76_000 - 1, 3)
    assert (f["threads_level"], f["threads_max_after"], f["threads_last"]) == (12, 36, 36)
    result.samples.append(at(DAY_S + 6 * 3600, 91_300))  # a step after the level: +20 %
    assert peer_figures(result)["r1/scheduler"]["rss_growth"] > FLAT
