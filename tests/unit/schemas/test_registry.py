"""The schema registry (schemas/registry.py): every schema an object at the top, valid examples, every topic a
registered type; the shipped JSON Schemas current."""

from __future__ import annotations

import json

import pytest

from opportune.components.bench.fuzz.payloads import BY_SCHEMA
from opportune.schemas import topics
from opportune.schemas.registry import TYPES, json_schema
from tests.conftest import ROOT


@pytest.mark.parametrize("name", sorted(TYPES))
def test_every_schema_has_an_object_at_the_top(name):
    schema = json_schema(name)
    assert schema["type"] == "object"
    assert schema["title"] == name
    # every reference resolves inside the document
    text = json.dumps(schema)
    for ref in {part.split('"')[0] for part in text.split('"$ref": "#/$defs/')[1:]}:
        assert ref in schema.get("$defs", {}), f"{name}: dangling $ref {ref}"


def test_the_shipped_json_schemas_are_current():

    folder = ROOT / "schemas" / "json"
    for name in TYPES:
        shipped = json.loads((folder / f"{name}.json").read_text())
        assert shipped == json_schema(name), f"schemas/json/{name}.json is stale: run `opportune schema`"


def test_every_schema_has_valid_examples_and_every_topic_a_registered_type():
    assert set(BY_SCHEMA) == set(TYPES)
    for topic in topics.TOPICS:
        assert TYPES[topic.schema] is topic.message, topic.name
        if topic.kind == "queryable":
            assert TYPES[topic.reply_schema] is topic.reply, topic.name
