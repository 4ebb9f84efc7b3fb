"""Public TSPTW instances as pools (components/bench/tsptw.py, bench/tsptw/)."""

from __future__ import annotations

import csv
import gzip
from pathlib import Path

import pytest

from opportune.components.bench import tsptw
from opportune.components.scheduler import plan
from opportune.components.verify.validator import validate, validate_reply
from opportune.schemas.solve import Scheduled, SolveOptions, entries_of


def kept(family: str, name: str) -> tsptw.Instance:
    return tsptw.load(tsptw.DATA / family / f"{name}.tsptw.gz")


def service_starts(inst: tsptw.Instance) -> list[int]:
    """The best tour's service start times, by the TSPTW's own rule (arrive,
    wait for the ready time), from the raw instance: not from the converter."""
    t, prev, out = 0, 0, []
    for node in inst.tour:
        t = max(t + inst.travel[prev][node], inst.windows[node][0])
        assert t <= inst.windows[node][1], f"{inst.name}: the kept tour is late at {node}"
        out.append(t)
        prev = node
    assert t + inst.travel[prev][0] <= inst.windows[0][1]
    return out


def test_every_kept_instance_loads_with_its_best_tour_and_a_tour_length_as_the_file_says():
    found = tsptw.instances()
    assert {i.family for i in found} == set(tsptw.FAMILIES)
    assert {i.customers for i in found if i.family == "dumas"} == {20, 40, 60, 80, 100, 150, 200}
    for inst in found:
        length = sum(inst.travel[a][b] for a, b in zip((0, *inst.tour), (*inst.tour, 0), strict=True))
        assert length == inst.best_known, inst.name
        assert sorted(inst.tour) == list(range(1, inst.customers + 1))
    with (tsptw.DATA / "best_known.csv").open() as f:
        table = {(r["family"], r["instance"]): r for r in csv.DictReader(f)}
    assert set(table) == {(i.family, i.name) for i in found}
    for inst in found:
        row = table[(inst.family, inst.name)]
        assert int(row["lkh3_tour_length"]) == inst.best_known
        assert row["best_tour_length"] in ("", row["lkh3_tour_length"])


@pytest.mark.slow
def test_the_full_sets_hold_every_dumas_and_gendreau_instance_each_with_its_tour():
    sizes = {"dumas-full": {20: 25, 40: 25, 60: 25, 80: 20, 100: 15, 150: 15, 200: 10},
             "gendreau-full": {20: 25, 40: 25, 60: 25, 80: 30, 100: 35}}  # fmt: skip
    for family, want in sizes.items():
        found = tsptw.instances([family])
        assert {n: sum(1 for i in found if i.customers == n) for n in want} == want
        for inst in found:
            length = sum(inst.travel[a][b] for a, b in zip((0, *inst.tour), (*inst.tour, 0), strict=True))
            assert length == inst.best_known, inst.name
            assert sorted(inst.tour) == list(range(1, inst.customers + 1)), inst.name
    # the kept instances are the full sets' own files, byte for byte
    for inst in tsptw.instances(["dumas", "gendreau"]):
        kept_file = tsptw.DATA / inst.family / f"{inst.name}.tsptw.gz"
        assert kept_file.read_bytes() == (tsptw.DATA / f"{inst.family}-full" / kept_file.name).read_bytes()
    # `all` stays the kept few
    assert {i.family for i in tsptw.instances()} == set(tsptw.FAMILIES)


@pytest.mark.slow
@pytest.mark.parametrize("family", tsptw.FULL)
def test_every_converted_instance_of_the_full_sets_accepts_its_tour_in_the_validator(family):
    for inst in tsptw.instances([family]):
        pool = tsptw.convert(inst).pool
        assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, list(pool.known)) == [], inst.name


@pytest.mark.parametrize("mapping", tsptw.MAPPINGS)
@pytest.mark.parametrize(
    "family,name",
    [("dumas", "n20w20.001"), ("dumas", "n40w20.001"), ("gendreau", "n20w200.001"), ("dumas", "n60w20.001")],
)
def test_a_converted_instance_accepts_its_best_tour_in_the_independent_validator(family, name, mapping):
    inst = kept(family, name)
    conv = tsptw.convert(inst, mapping=mapping)
    pool = conv.pool
    assert [e.subtask_id for e in pool.known] == [f"c{k}" for k in inst.tour]
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, list(pool.known)) == []
    # each end is the TSPTW's service start, scaled (plus at most the zero-distance hops before it),
    # and, with service windows, plus the one unit of operation after it
    op = 1 if mapping == "service" else 0
    for entry, t in zip(pool.known, service_starts(inst), strict=True):
        assert (conv.scale * t + op) * 60 <= entry.end_s <= (conv.scale * t + op + conv.zero_hops) * 60


def test_with_service_windows_the_ready_time_and_deadline_are_the_service_window():
    inst = kept("dumas", "n20w20.001")
    conv = tsptw.convert(inst)
    for sub, (a, b) in zip(conv.pool.subtasks, inst.windows[1:], strict=True):
        assert sub.earliest_service_s == conv.scale * a * 60
        assert sub.latest_service_s is not None and sub.latest_service_s <= conv.scale * b * 60
        assert sub.earliest_start_s == 60  # the first hop costs scale * d like every other


def test_the_mapping_stays_a_relaxation_with_shared_points_and_says_its_scale():
    inst = kept("dumas", "n40w20.001")  # two customers at one point
    conv = tsptw.convert(inst, mapping="relaxed")
    assert conv.zero_hops == 1 and conv.scale == 2
    assert len(conv.pool.map.locations) == inst.customers  # 41 nodes, one point shared
    for sub, (a, b) in zip(conv.pool.subtasks, inst.windows[1:], strict=True):
        assert sub.latest_end_s <= (conv.scale * b + conv.zero_hops) * 60
        assert sub.earliest_start_s <= conv.scale * a * 60


@pytest.mark.parametrize("mapping,code", [("service", "service_late"), ("relaxed", "window_end")])
def test_a_route_that_breaks_the_windows_is_refused_by_the_validator(mapping, code):
    inst = kept("dumas", "n20w20.001")
    conv = tsptw.convert(inst, mapping=mapping)
    pool = conv.pool
    backwards = conv.route(list(reversed(inst.tour)))
    found = validate(pool.subtasks, pool.map, pool.state, pool.now_s, backwards)
    assert any(v.code == code for v in found)


@pytest.mark.parametrize(
    "family,name,priorities", [("dumas", "n20w20.001", "ones"), ("gendreau", "n20w120.001", "random")]
)
def test_small_instances_solve_and_every_schedule_passes_the_validator(family, name, priorities):
    conv = tsptw.convert(kept(family, name), priorities)
    pool = conv.pool
    if priorities == "random":
        assert len({s.priority for s in pool.subtasks}) > 1
    reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=2.0))
    assert isinstance(reply, Scheduled) and entries_of(reply)
    assert validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply) == []
    known = sum(e.priority * e.end_s for e in pool.known) // 60
    if reply.solution_type == "optimal":
        assert reply.objective <= known  # the best tour is one schedule of the pool


def test_bad_files_say_what_and_where(tmp_path: Path):
    good = gzip.decompress((tsptw.DATA / "dumas" / "n20w20.001.tsptw.gz").read_bytes()).decode()
    with pytest.raises(tsptw.TsptwError, match="DIMENSION 21"):
        tsptw.parse_instance(good.replace("0 19 17 34 7 20", "0 19 17 34 7", 1), "x.tsptw")
    with pytest.raises(tsptw.TsptwError, match=r"x.tsptw:\d+: not a list of integers"):
        tsptw.parse_instance(good.replace("0 19 17 34 7 20", "0 19 17 34 seven 20", 1), "x.tsptw")
    with pytest.raises(tsptw.TsptwError, match="symmetric"):
        tsptw.parse_instance(good.replace("0 19 17 34 7 20", "0 18 17 34 7 20", 1), "x.tsptw")
    with pytest.raises(tsptw.TsptwError, match="a tour visits every node"):
        tsptw.parse_tour("TOUR_SECTION\n1\n2\n2\n-1\n", "t.tour", 3)
    lonely = tmp_path / "dumas" / "n20w20.001.tsptw.gz"
    lonely.parent.mkdir()
    lonely.write_bytes((tsptw.DATA / "dumas" / "n20w20.001.tsptw.gz").read_bytes())
    with pytest.raises(tsptw.TsptwError, match="want one tour file"):
        tsptw.instances(["dumas"], root=tmp_path)
    with pytest.raises(tsptw.TsptwError, match="the mapping is service or relaxed"):
        tsptw.convert(kept("dumas", "n20w20.001"), mapping="exact")
    with pytest.raises(tsptw.TsptwError, match="unknown TSPTW family"):
        tsptw.instances(["ascheuer"])
    with pytest.raises(tsptw.TsptwError, match="no TSPTW instances here"):
        tsptw.instances(root=tmp_path / "nowhere")


def test_cpsat_solves_the_same_model_with_its_service_windows():
    pytest.importorskip("ortools")
    from opportune.components.bench.solve_bench import known_objective, solve_with_cpsat

    pool = tsptw.convert(kept("dumas", "n20w20.001")).pool
    run, _ = solve_with_cpsat(pool, 5.0, 0.0)
    assert run.objective is not None and run.violations == []  # the validator checks its schedule
    known = known_objective(pool)
    assert known is not None and run.objective <= known
    relaxed = tsptw.convert(kept("dumas", "n20w20.001"), mapping="relaxed").pool
    assert solve_with_cpsat(relaxed, 5.0, 0.0)[0].violations == []
