"""The Pyomo model (components/scheduler/model.py): both formulations reach the same optimum, and the constraint
blocks are named as the slides name them."""

from __future__ import annotations

import pytest

from opportune.components.domain.pool import load_pool
from opportune.schemas.solve import Optimal, SolveOptions
from tests.conftest import POOLS, solve_pool


@pytest.mark.parametrize("name", ["coffee", "coffee_vip", "direct", "blocked"])
def test_both_formulations_find_the_same_optimum(name):
    pool = load_pool(POOLS / f"{name}.toml")
    mine = solve_pool(pool, SolveOptions(model="opportune", time_limit_s=60))
    paper = solve_pool(pool, SolveOptions(model="paper", time_limit_s=60))
    assert isinstance(mine, Optimal) and isinstance(paper, Optimal)
    assert mine.objective == paper.objective


@pytest.mark.parametrize("formulation", ["opportune", "paper"])
def test_the_mip_names_its_constraint_blocks_as_the_slides_do(formulation, tmp_path):
    import pyomo.environ as pyo

    from opportune.components.scheduler.model import build
    from opportune.components.scheduler.problem import build_problem

    pool = load_pool(POOLS / "coffee.toml")
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, pool.options)
    model = build(p, formulation).model
    names = {c.local_name for c in model.component_objects(pyo.Constraint)}
    assert {"chain_in", "chain_origin", "previous_travel", "depends", "cooldown"} <= names, names
    assert (("order_ahead" in names) if formulation == "opportune" else ("previous_start" in names))
    lp = tmp_path / "coffee.lp"
    model.write(str(lp), io_options={"symbolic_solver_labels": True})
    text = lp.read_text()
    assert "cooldown(1)" in text and "depends(1)" in text  # the delivery depends on the make step
