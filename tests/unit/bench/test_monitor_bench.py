"""The monitor bench's core (components/bench/monitor_bench.py): it runs, and looks up only what changed."""

from __future__ import annotations


def test_the_monitor_bench_core_runs_and_looks_up_only_changes():
    from opportune.components.bench.monitor_bench import bench_monitor_core

    result = bench_monitor_core(tasks=100, updates=200)
    assert result["tasks"] == 100 and result["updates_per_s"] > 0
    assert result["looked_up_per_update"] <= 5  # a few parameters change per update, whatever the pool
