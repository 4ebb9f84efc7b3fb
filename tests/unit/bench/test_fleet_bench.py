"""The fleet bench's request stream (components/bench/fleet_bench.py)."""

from __future__ import annotations


# -- the bench's stream and figures -------------------------------------------------
def test_the_bench_stream_grows_with_the_fleet_and_keeps_the_three_robot_one():
    from opportune.components.bench.fleet_bench import compared, stream
    from opportune.components.bench.generate import PoolGenerator

    three = stream(36, 1, 180, 3)
    pool = PoolGenerator().pool(36, 1, "office", horizon_min=180)
    assert three == sorted((r for _, r in pool.requests), key=lambda r: r.earliest_start_s)
    ten = stream(120, 1, 180, 10)  # one single-robot day per three robots: three pools of 40 subtasks
    kinds = {"GoTo": 1, "DeliverMessage": 1, "AttendVIP": 1, "Escort": 2, "Transport": 2, "DeliverDrink": 2}
    assert sum(kinds[r.type] for r in ten) == 120
    assert [r.earliest_start_s for r in ten] == sorted(r.earliest_start_s for r in ten)
    paced = [{"policy": "cost", "weighted_end_min": 90.0, "weighted_past_window_start_min": 30.0},
             {"policy": "random", "weighted_end_min": 100.0, "weighted_past_window_start_min": 40.0}]  # fmt: skip
    assert compared(paced) == {"random": {"weighted_end_min": 10.0, "weighted_past_window_start_min": 25.0}}
