"""The recorder's channels (components/recorder/channels.py): a sample's schema from its encoding else from the
topic table; every message of the committed demo fits its channel's JSON Schema."""

from __future__ import annotations

import json

import jsonschema
from mcap.reader import make_reader

from opportune.components.recorder.channels import (
    message_encoding,
    table_schema,
)
from tests.conftest import ROOT

DEMO = ROOT / "recordings" / "demo.mcap"


def test_schema_from_the_encoding_else_from_the_topic_table():
    assert (
        table_schema("opportune/r/data/state", "application/json;opportune.RobotState")
        == "opportune.RobotState"
    )
    assert table_schema("opportune/r/data/status/t1-GoTo", "application/json") == "opportune.TaskStatus"
    assert table_schema("opportune/r/data/solve/reply", "zenoh/bytes") == "opportune.SolveReply"
    assert table_schema("opportune/r/alive/task", "") == "opportune.Liveliness"
    assert table_schema("opportune/r/data/dashboard/x", "application/json") is None  # in no table
    assert table_schema("opportune/r/data/moves", "application/json;example.Moves") == "example.Moves"
    assert message_encoding("application/json;opportune.Schedule") == "json"
    assert message_encoding("zenoh/bytes") == "json"  # a plain client's json.dumps
    assert message_encoding("image/png") == "image/png"


def test_every_message_of_the_committed_demo_fits_its_channels_schema():
    with open(DEMO, "rb") as f:
        reader = make_reader(f)
        validators: dict[int, jsonschema.Draft202012Validator] = {}
        n = 0
        for schema, channel, message in reader.iter_messages():
            assert schema is not None and schema.encoding == "jsonschema", channel.topic
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[schema.id].validate(json.loads(message.data))
            n += 1
    assert n > 200
