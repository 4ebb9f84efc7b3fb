"""``opportune bench solve --clock``: the scheduler on the CPU clock of a worker
process (components/bench/cpu_clock.py), the report naming the clock, and a
bad ``--clock`` refused by the parser."""

from __future__ import annotations

import io
import json
import pickle
import time
from pathlib import Path

import pytest

from opportune.components.bench.cpu_clock import READY, CpuClockScheduler, serve
from opportune.components.bench.routes import RouteGenerator
from opportune.components.bench.solve_bench import run_bench
from opportune.components.cli import main
from opportune.components.verify.validator import validate_reply
from opportune.schemas.solve import Scheduled, SolveOptions


def test_a_run_on_the_cpu_clock_names_it_and_every_schedule_passes_the_validator(tmp_path: Path):
    lines: list[str] = []
    # pools of 8 and 12 (the MIP may follow the searches there) and 20 (searches only)
    code = run_bench("C", ["office"], ["1s"], ["opportune"], tmp_path, per_size=1, sizes=[8, 12],
                     progress=lines.append, clock="cpu")  # fmt: skip
    assert code == 0, lines
    code = run_bench("routes", ["day"], ["1s"], ["opportune"], tmp_path, per_size=1, sizes=[20],
                     progress=lines.append, clock="cpu")  # fmt: skip
    assert code == 0, lines
    for stem in ("solve-C-office-1s-n8+12-cpu", "solve-routes-day-1s-n20-cpu"):
        result = json.loads((tmp_path / f"{stem}.json").read_text())
        assert result["clock"] == "cpu" and result["clocks"] == {"opportune": "cpu"}
        assert result["load"]["cores"] and len(result["load"]["start"]) == 3
        records = result["records"]
        assert records and all(r["clock"] == "cpu" and r["wall_s"] is not None for r in records)
        # every pool here has a planted schedule: each run returned one, and the validator accepted it
        assert all(r["objective"] is not None and r["violations"] == [] for r in records), records
        assert result["mismatches"] == []
        text = (tmp_path / f"{stem}.md").read_text()
        assert "Clock: cpu." in text and "CPU seconds of that process" in text and "load average" in text
    assert not (tmp_path / "solve-C-office-1s-n8+12.json").exists()  # a wall-clock run's file is not overwritten
    assert any("CPU s)" in line for line in lines)


def test_the_worker_answers_with_a_reply_the_validator_accepts_and_its_cpu_time():
    pool = RouteGenerator().pool(12, 3, "chains")
    with CpuClockScheduler() as worker:
        solved = worker.plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=1.0))
        again = worker.plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=1.0))
    assert isinstance(solved.reply, Scheduled) and isinstance(again.reply, Scheduled)
    assert validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, solved.reply) == []
    assert validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, again.reply) == []
    assert solved.cpu_s > 0 and solved.wall_s > 0 and again.cpu_s > 0  # one worker solves pool after pool
    assert worker.process.poll() is not None  # closed with the run: no worker left behind


def test_a_wall_clock_run_says_so(tmp_path: Path):
    code = run_bench("C", ["office"], ["1s"], ["opportune"], tmp_path, per_size=1, sizes=[8],
                     progress=lambda line: None)  # fmt: skip
    assert code == 0
    result = json.loads((tmp_path / "solve-C-office-1s-n8.json").read_text())
    assert result["clock"] == "wall" and all(r["clock"] == "wall" for r in result["records"])
    assert "Clock: wall." in (tmp_path / "solve-C-office-1s-n8.md").read_text()


def test_cpsat_beside_the_cpu_clock_is_said_to_be_on_the_wall_clock(tmp_path: Path):
    pytest.importorskip("ortools")
    code = run_bench("C", ["office"], ["1s"], ["opportune", "cpsat"], tmp_path, per_size=1, sizes=[8],
                     progress=lambda line: None, clock="cpu")  # fmt: skip
    assert code == 0
    result = json.loads((tmp_path / "solve-C-office-1s-n8-cpu.json").read_text())
    assert result["clocks"] == {"opportune": "cpu", "cpsat": "wall"}
    assert {r["solver"]: r["clock"] for r in result["records"]} == {"opportune": "cpu", "cpsat": "wall"}
    text = (tmp_path / "solve-C-office-1s-n8-cpu.md").read_text()
    assert "cpsat: wall clock" in text and "Opportune's in CPU seconds; cpsat's in wall seconds" in text


def test_a_process_that_has_imported_the_scheduler_is_refused_and_keeps_its_clock():
    # this process has (the bench imports it): the worker must say so, not solve on a half-replaced clock
    answers = io.BytesIO()
    before = time.perf_counter
    serve(io.BytesIO(), answers)
    said = pickle.loads(answers.getvalue())
    assert said != READY and "imported before the clock" in said
    assert time.perf_counter is before


def test_a_bad_clock_is_refused_by_the_parser_and_nothing_is_written(tmp_path: Path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["bench", "solve", "--set", "C", "--clock", "sundial", "--out", str(tmp_path)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--clock" in err and "invalid choice" in err and "sundial" in err and "wall" in err and "cpu" in err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="clock 'sundial'"):
        run_bench("C", ["office"], ["1s"], ["opportune"], tmp_path, clock="sundial")
    assert list(tmp_path.iterdir()) == []
