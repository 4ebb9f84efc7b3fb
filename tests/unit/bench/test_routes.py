"""The second pool generator (components/bench/routes.py) and the three
families of ``opportune bench solve``, each solved on a few small pools
with every schedule checked by the independent validator."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from opportune.components.bench.generate import PoolGenerator
from opportune.components.bench.routes import RouteGenerator
from opportune.components.bench.solve_bench import groups, known_objective, run_bench
from opportune.components.scheduler import plan
from opportune.components.verify.validator import validate, validate_reply
from opportune.schemas.solve import Scheduled, SolveOptions


def test_the_same_seed_gives_the_same_pool_and_the_classes_differ():
    gen = RouteGenerator()
    assert gen.pool(30, 4, "day") == gen.pool(30, 4, "day")
    assert gen.pool(30, 4, "day").subtasks != gen.pool(30, 5, "day").subtasks
    chains, day = gen.pool(50, 0, "chains"), gen.pool(50, 0, "day")
    cooled = lambda p: sum(1 for s in p.subtasks if s.cooldown_s is not None)  # noqa: E731
    assert cooled(chains) > cooled(day)
    with pytest.raises(ValueError, match="day or chains"):
        gen.pool(10, 0, "office")  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["day", "chains"])
@pytest.mark.parametrize("size", [20, 50, 100])
def test_every_pool_holds_its_walked_route_as_a_schedule_the_validator_accepts(kind, size):
    pool = RouteGenerator().pool(size, 1, kind)
    assert len(pool.subtasks) == size == len(pool.known)
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, list(pool.known)) == []
    # a dependent subtask ends within its cool-down of what it depends on, in the walk as in the pool
    assert any(s.depends_on for s in pool.subtasks)
    # the pool does not list its subtasks in the walked order
    assert [s.id for s in pool.subtasks] != [e.subtask_id for e in pool.known]


def test_a_walked_route_with_one_end_moved_past_its_window_is_refused():
    pool = RouteGenerator().pool(20, 2, "day")
    late = list(pool.known)
    last = late[-1]
    sub = next(s for s in pool.subtasks if s.id == last.subtask_id)
    late[-1] = type(last)(**{**{f: getattr(last, f) for f in last.__struct_fields__}, "end_s": sub.latest_end_s + 60})
    assert any(v.code == "window_end" for v in validate(pool.subtasks, pool.map, pool.state, pool.now_s, late))


@pytest.mark.parametrize(
    "make",
    [
        lambda: RouteGenerator().pool(10, 0, "day"),
        lambda: RouteGenerator().pool(12, 3, "chains"),
        lambda: PoolGenerator().pool(12, 0, "wide"),
    ],
    ids=["routes-day", "routes-chains", "first-generator-wide"],
)
def test_small_pools_of_each_generator_solve_and_every_schedule_passes_the_validator(make):
    pool = make()
    reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=2.0))
    assert isinstance(reply, Scheduled)
    assert validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply) == []
    known = known_objective(pool)
    if known is not None and reply.solution_type == "optimal":
        assert reply.objective <= known


def test_the_families_run_names_each_part_and_its_sizes():
    parts = groups("families", ["all"], 1, [20], "ones")
    assert [(s, k) for s, k, _ in parts] == [("wide", "wide"), ("routes", "day"), ("routes", "chains"), ("tsptw", "all")]
    assert all(len(items) == 1 and items[0].size == 20 for _, _, items in parts)
    tsptw_random = groups("tsptw", ["dumas"], None, [20], "random")[0][2]
    assert [i.name for i in tsptw_random] == ["dumas-n20w20.001-p0", "dumas-n20w60.001-p0"]


def test_one_run_reports_the_three_families_and_the_pools_it_missed(tmp_path: Path):
    lines: list[str] = []
    code = run_bench("families", ["all"], ["1s"], ["opportune"], tmp_path, per_size=1, sizes=[20],
                     progress=lines.append)  # fmt: skip
    assert code == 0, lines
    records = json.loads((tmp_path / "solve-families-all-1s-n20.json").read_text())
    assert {r["set"] for r in records["records"]} == {"wide", "routes", "tsptw"}
    assert all(r["violations"] == [] for r in records["records"])
    text = (tmp_path / "solve-families-all-1s-n20.md").read_text()
    assert "no schedule although one is known on" in text
