"""The name rule, said once (schemas/names.py), is the one every checker applies: the wire's
``Name``, a key's chunk and a deployment's ``KeyName``, the command line's ``--robot``,
``--request-id`` and ``cancel TASK``, the dashboard's Idempotency-Key; and msgspec's message
for a name that breaks it is said in words."""

from __future__ import annotations

import argparse
import re
from typing import get_type_hints

import msgspec
import pytest

from opportune.components.dashboard.web import IDEMPOTENCY_KEY
from opportune.components.launcher.arguments import robot_name
from opportune.components.launcher.spec import KeyName
from opportune.components.ros2.config import Ros2BridgeConfig, RosName
from opportune.schemas.clock import Zone
from opportune.schemas.codec import validation_place
from opportune.schemas.common import Name
from opportune.schemas.keys import chunk
from opportune.schemas.names import CHUNK_PATTERN, CHUNK_WHOLE, NAME_WHOLE
from opportune.schemas.ros2 import Uuid

SAMPLES = ["r1", "t1-Deliver.drink_2", "a:b", "a b", "a/b", "a*", "", "x" * 64, "x" * 65, "é", "tab\t", "-.-",
           "r1\n", "r1\n\n", "\nr1"]


class Named(msgspec.Struct):
    name: Name


class Keyed(msgspec.Struct):
    robot: KeyName


def wire_takes(kind: type[msgspec.Struct], value: str) -> bool:
    try:
        msgspec.convert({next(iter(kind.__struct_fields__)): value}, kind)
    except msgspec.ValidationError:
        return False
    return True


def parser_takes(value: str) -> bool:
    try:
        robot_name(value)
    except argparse.ArgumentTypeError:
        return False
    return True


def key_takes(value: str) -> bool:
    try:
        chunk(value, "a robot")
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("value", SAMPLES)
def test_every_checker_of_a_name_takes_the_same_names(value: str) -> None:
    name = wire_takes(Named, value)
    assert name == bool(re.fullmatch(NAME_WHOLE, value)) == bool(IDEMPOTENCY_KEY.fullmatch(value))
    one_chunk = wire_takes(Keyed, value)
    assert one_chunk == parser_takes(value) == bool(re.fullmatch(CHUNK_WHOLE, value))
    assert key_takes(value) == bool(re.match(CHUNK_PATTERN, value))  # a key's chunk: any length
    assert one_chunk == (key_takes(value) and len(value) <= 64)
    assert not one_chunk or name  # a chunk is always a name; ':' makes a name that is no chunk
    assert (value == "a:b") == (name and not one_chunk)
    assert not (name and "\n" in value)  # "$" alone let a last newline through: "r1\n" went into keys


# Every pattern of a wire type or a config field, with a value it takes: a newline after that
# value is refused (Python's "$" matches before a last newline; each pattern ends "$(?!\n)").
PATTERNED = [
    (Name, "r1"), (KeyName, "r1"), (Zone, "Europe/Paris"), (Uuid, "0" * 32), (RosName, "/cmd_vel"),
    (get_type_hints(Ros2BridgeConfig, include_extras=True)["namespace"], "/robot1"),
]


@pytest.mark.parametrize(("kind", "value"), PATTERNED, ids=lambda x: getattr(x, "__name__", None) or str(x)[:20])
def test_a_patterned_field_refuses_its_value_with_a_newline_after_it(kind: object, value: str) -> None:
    assert msgspec.convert(value, kind) == value
    for bad in (value + "\n", "\n" + value, value + "\n\n"):
        with pytest.raises(msgspec.ValidationError):
            msgspec.convert(bad, kind)


def test_a_name_that_breaks_the_rule_is_said_in_words() -> None:
    with pytest.raises(msgspec.ValidationError) as bad_name:
        msgspec.convert({"name": "a b"}, Named)
    assert validation_place(bad_name.value) == ("Expected a name: letters, digits or _ . : - (no spaces)", "$.name")
    with pytest.raises(msgspec.ValidationError) as bad_chunk:
        msgspec.convert({"robot": "a:b"}, Keyed)
    assert validation_place(bad_chunk.value) == ("Expected a name: letters, digits or _ . - (no spaces)", "$.robot")
