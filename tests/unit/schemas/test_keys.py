"""Key expressions (schemas/keys.py): under the robot's namespace, on separate branches; services and liveliness."""

from __future__ import annotations

import pytest

from opportune.schemas import topics
from opportune.schemas.keys import Keys


def test_keys_of_the_services_and_liveliness():
    k = Keys("r1")
    assert k.of(topics.TASK_SERVICE) == "opportune/r1/srv/tasks"
    assert k.peer_of("opportune/r1/alive/task") == "task"
    with pytest.raises(ValueError):
        k.peer_of("opportune/r2/alive/task")


def test_keys_live_under_the_robot_namespace_on_separate_branches():
    k = Keys("cobot1")
    assert k.of(topics.STATE) == "opportune/cobot1/data/state"
    assert k.of(topics.STATUS, "t7") == "opportune/cobot1/data/status/t7"
    assert k.of(topics.SOLVE_SERVICE) == "opportune/cobot1/srv/solve"
    assert k.alive("scheduler") == "opportune/cobot1/alive/scheduler"
    assert k.schema("example.Moves") == "opportune/cobot1/schema/example.Moves"
    branches: dict[str, tuple[str, ...]] = {"publication": ("data/",), "queryable": ("srv/", "schema/"),
                                            "liveliness": ("alive/",)}  # fmt: skip
    for topic in topics.TOPICS:  # each kind on its own branch: a wildcard on one never sees another
        assert k.of(topic).removeprefix("opportune/cobot1/").startswith(branches[topic.kind]), topic.name
    with pytest.raises(ValueError):
        Keys("bad/robot")
    with pytest.raises(ValueError):
        k.of(topics.STATUS, "a*b")
