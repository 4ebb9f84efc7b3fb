"""The task pool (components/task/pool.py): its settings and the two state values, nothing more."""

from __future__ import annotations

from opportune.components.task.held import Kept, Working
from tests.unit.cores import COFFEE, NOTE, World


def test_the_pool_holds_its_settings_and_the_two_state_values_only(office):
    """Whatever the core does, its state is the durable value and the working one."""
    world = World(office)
    world.submit(COFFEE)
    world.submit(NOTE)
    world.run(600)
    assert isinstance(world.task.kept, Kept) and isinstance(world.task.work, Working)
    assert set(vars(world.task)) == {"pooled"}
    assert set(vars(world.task.pooled)) == {"map", "robot", "options", "max_active", "policy", "kept", "work"}
