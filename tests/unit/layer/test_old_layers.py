"""Layers written against earlier versions' documented API still run, each old name warned.

The layer API is the supported surface of :mod:`opportune.layer`; a name it
replaces keeps working for one version with a DeprecationWarning saying what
replaces it (CHANGELOG.md).  The example layer of docs/layers.md, as 0.1 and
as 0.2 documented it (``tests/unit/layer/old/``, word for word), is imported
and run here on the mock link: it hears poses, counts arrivals, publishes the
count with its schema named, and answers for the schema of the topic it
brings, as it did."""

from __future__ import annotations

import importlib
import sys
import warnings
from types import ModuleType

import msgspec
import pytest

import opportune.layer
from opportune.components.layer.testing import MockLayer
from opportune.schemas.codec import decode, encode
from opportune.schemas.keys import Keys
from opportune.schemas.navigation import Pose
from opportune.schemas.records import TopicSchema
from opportune.schemas.topics import STATE


def fresh(name: str) -> tuple[ModuleType, list[str]]:
    """The module imported anew, and the deprecation warnings its import said."""
    sys.modules.pop(name, None)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        module = importlib.import_module(name)
    return module, [str(w.message) for w in said if issubclass(w.category, DeprecationWarning)]


def arrive(layer: MockLayer, goal: str, t_s: float) -> None:
    layer.sample("below_state", Pose(robot="r", t_s=t_s, from_location="A", to_location="B", goal_id=goal,
                                     goal="B", status="arrived"))  # fmt: skip
    layer.run()


def count_moves(module: ModuleType) -> list[str]:
    """Run the module's layer on the mock link; what it published, and the warnings said meanwhile."""
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        with MockLayer(module.MoveCounter, {"robot": "r", "name": "moves"}) as layer:
            assert layer.link.key("below_state") == "opportune/r/data/nav/pose"
            assert layer.link.key("up") == "opportune/r/data/moves"
            arrive(layer, "g1", 10.0)
            arrive(layer, "g1", 10.5)  # the same goal again, while the robot stands: no new arrival
            arrive(layer, "g2", 20.0)
            puts = [(k, p) for what, k, p in layer.session.log if what == "put"]
            assert [k for k, _ in puts] == ["opportune/r/data/moves"] * 2  # once at first, once at g2
            assert [msgspec.json.decode(p) for _, p in puts] == [
                {"t_s": 10.0, "arrivals": 1}, {"t_s": 20.0, "arrivals": 2}]  # fmt: skip
            # it brings its topic: the schema named as the layer named it, answered on schema/<name>
            assert layer.link.topic("up").schema == "example.Moves"
            schema_key = "opportune/r/schema/example.Moves"
            assert schema_key in layer.session.queryables
            query = layer.query_key(schema_key, None)
            layer.run()
            ((how, payload),) = query.replies
            told = decode(payload, TopicSchema)
            assert how == "ok" and told.key == "opportune/r/data/moves"
            assert msgspec.json.decode(told.json_schema)["required"] == ["t_s", "arrivals"]
    return [str(w.message) for w in said if issubclass(w.category, DeprecationWarning)]


def test_the_layer_0_1_documented_runs_warned_with_what_replaces_each_old_name():
    module, at_import = fresh("tests.unit.layer.old.moves_0_1")
    assert any("opportune.components.layer.Layer is deprecated" in w and "from opportune.layer" in w
               for w in at_import)  # fmt: skip
    said = count_moves(module)
    assert any("role 'below_state' as a function of Keys is deprecated" in w
               and "subscribes(...)" in w and "topics.NAV_POSE" in w for w in said)  # fmt: skip
    assert any("role 'up' as a function of Keys" in w for w in said)
    assert any("Link.upward(role, schema, period_s) is deprecated" in w and "Link.upward(role, period_s)" in w
               for w in said)  # fmt: skip
    assert any("Link.receive(role, Type, handler) is deprecated" in w for w in said)


def test_the_layer_0_2_documented_runs_warned_where_each_name_lives_now():
    module, at_import = fresh("tests.unit.layer.old.moves_0_2")
    assert any("opportune.components.layer.LayerConfig is deprecated" in w for w in at_import)
    assert any("opportune.components.layer.keys.publishes is deprecated" in w and "from opportune.layer" in w
               for w in at_import)  # fmt: skip
    assert count_moves(module) == []  # the rest of it is this version's API as it was


class _StateConfig(opportune.layer.LayerConfig, kw_only=True, forbid_unknown_fields=True):
    ROLES = {"up": Keys.state, "below": Keys.status}


class _StateLayer(opportune.layer.Layer):
    """0.1's other forms: Keys methods as roles, publish with the schema named."""

    Config = _StateConfig


def test_0_1_keys_methods_and_publish_with_a_schema_still_work_warned():
    with pytest.warns(DeprecationWarning, match=r"Keys\.state\(\) is deprecated.*Keys\.of\(topics\.STATE\)"):
        assert Keys("r").state() == "opportune/r/data/state"
    with pytest.warns(DeprecationWarning, match=r"Keys\.status\(\)"):
        assert Keys("r").status("t1") == "opportune/r/data/status/t1"
    with pytest.warns(DeprecationWarning), MockLayer(_StateLayer, {"robot": "r", "name": "s"}) as layer:
        assert layer.link.topic("up") is STATE  # the method's row: its type and schema
        status = opportune.layer.topics.STATUS.message(task_id="t1", state="accepted", t_s=0.0)
        layer.link.publish("below", status, "opportune.TaskStatus", "t1")  # 0.1: the schema, then the chunk
        ((what, key, payload),) = layer.session.log
        assert (what, key) == ("put", "opportune/r/data/status/t1") and payload == encode(status)


def test_the_public_surface_is_one_module_whose_all_says_it():
    names = set(opportune.layer.__all__)
    assert {"Layer", "LayerConfig", "Link", "Upward", "run_layer", "publishes", "subscribes", "answers", "asks",
            "watches", "topics", "Topic", "publication"} <= names  # fmt: skip
    for name in names:
        assert getattr(opportune.layer, name) is not None, name
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the public module itself warns of nothing
        importlib.reload(opportune.layer)
