"""The repair policy by default (issue 27, item 2): the weighed one, in the task peer's
configuration and in every built-in deployment's task peers; the slides' stays selectable."""

from __future__ import annotations

import tomllib
from pathlib import Path

import msgspec
import pytest

from opportune.components.task.peer import TaskConfig
from opportune.components.task.repair import POLICIES

DEPLOY = Path(__file__).resolve().parents[3] / "deploy"


def test_the_task_peer_repairs_with_the_weighed_policy_unless_told_otherwise():
    assert TaskConfig(map="office", robot="r", name="task").policy == "weighed"
    assert msgspec.convert({"map": "office", "robot": "r", "name": "task", "policy": "slides"}, TaskConfig).policy == "slides"
    assert set(POLICIES) == {"slides", "weighed", "lookahead"}
    with pytest.raises(msgspec.ValidationError):
        msgspec.convert({"map": "office", "robot": "r", "name": "task", "policy": "hope"}, TaskConfig)


@pytest.mark.parametrize("name", sorted(p.stem for p in DEPLOY.glob("*.toml") if 'kind = "task"' in p.read_text()))
def test_every_built_in_deployment_names_the_default_policy(name):
    # the file's tables as written (loading ros2.toml through the launcher needs the ros2 extra)
    data = tomllib.loads((DEPLOY / f"{name}.toml").read_text())
    peers = data.get("peers", []) + data.get("robots", {}).get("peers", [])
    tasks = [p for p in peers if p.get("kind") == "task"]
    assert tasks, name
    assert all(p.get("config", {}).get("policy") == "weighed" for p in tasks), name
