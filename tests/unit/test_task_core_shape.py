"""The task layer's core is classes composed, not one class mixed from several files."""

from __future__ import annotations

import ast
from pathlib import Path

from opportune.components.task import core
from opportune.components.task.core import TaskLayer
from opportune.components.task.held import Kept, Working
from opportune.components.task.pool import Pool
from tests.unit.cores import COFFEE, NOTE, World

TASK = Path(core.__file__).parent


def test_the_task_layer_inherits_nothing():
    assert TaskLayer.__mro__ == (TaskLayer, object)
    assert Pool.__mro__ == (Pool, object)


def test_no_class_of_the_task_layer_derives_from_another_of_its_modules_but_the_policy():
    """A base from a sibling module is the repair policy (a policy to vary: the
    weighed one), never a part of the core's state or behaviour."""
    found = []
    for path in sorted(TASK.glob("*.py")):
        tree = ast.parse(path.read_text())
        siblings = {
            alias.asname or alias.name: node.module
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.level == 1
            for alias in node.names
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                found += [(path.name, node.name, base.id) for base in node.bases
                          if isinstance(base, ast.Name) and base.id in siblings]  # fmt: skip
    assert found == [("weighed.py", "WeighedRepair", "Repair")]


def test_the_pool_holds_its_settings_and_the_two_state_values_only(office):
    """Whatever the core does, its state is the durable value and the working one."""
    world = World(office)
    world.submit(COFFEE)
    world.submit(NOTE)
    world.run(600)
    assert isinstance(world.task.kept, Kept) and isinstance(world.task.work, Working)
    assert set(vars(world.task)) == {"pooled"}
    assert set(vars(world.task.pooled)) == {"map", "robot", "options", "max_active", "policy", "kept", "work"}
