"""Fixtures of the unit tests: the pure cores wired together (tests/unit/cores.py)."""

from __future__ import annotations

import pytest

from opportune.schemas.map import Map
from tests.unit.cores import World


@pytest.fixture
def world(office: Map) -> World:
    return World(office)
