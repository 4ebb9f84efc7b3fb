"""The name rule, said once (schemas/names.py), is the one every checker applies: the wire's
``Name``, a key's chunk and a deployment's ``KeyName``, the command line's ``--robot``,
``--request-id`` and ``cancel TASK``, the dashboard's Idempotency-Key; and msgspec's message
for a name that breaks it is said in words."""

from __future__ import annotations

import argparse
import json
import re
from typing import get_type_hints

import msgspec
import pytest

from opportune.components.dashboard.web import IDEMPOTENCY_KEY
from opportune.components.launcher.arguments import robot_name
from opportune.components.launcher.spec import DeploymentFile, KeyName
from opportune.components.ros2.config import Ros2BridgeConfig, RosName
from opportune.components.runtime.config import PeerConfig
from opportune.schemas.clock import Zone
from opportune.schemas.common import Name
from opportune.schemas.keys import chunk
from opportune.schemas.names import CHUNK_WHOLE, NAME_WHOLE
from opportune.schemas.ros2 import Uuid
from tests.conftest import ROOT

# Each sample, and whether it is a name and whether it is a key's chunk, said here by hand (the
# checkers are compared with this, not with the module they share)
SAMPLES = {
    "r1": (True, True), "t1-Deliver.drink_2": (True, True), "-.-": (True, True), "x" * 64: (True, True),
    "a:b": (True, False), "x" * 65: (False, False), "": (False, False), "a b": (False, False),
    "a/b": (False, False), "a*": (False, False), "é": (False, False), "tab\t": (False, False),
    "r1\n": (False, False), "r1\n\n": (False, False), "\nr1": (False, False),
}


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


@pytest.mark.parametrize("value", list(SAMPLES))
def test_every_checker_of_a_name_takes_the_names_the_rule_says(value: str) -> None:
    name, one_chunk = SAMPLES[value]
    # the wire's Name, the request ids the command line and the dashboard check
    assert wire_takes(Named, value) == name == bool(re.fullmatch(NAME_WHOLE, value))
    assert bool(IDEMPOTENCY_KEY.fullmatch(value)) == name
    # a key's chunk: a deployment's names, --robot, the key builder (which sets no length)
    assert wire_takes(Keyed, value) == one_chunk == parser_takes(value) == bool(re.fullmatch(CHUNK_WHOLE, value))
    assert key_takes(value) == (one_chunk or value == "x" * 65)


# A few patterned types, with a value each takes: a newline after that value, or before it, is
# refused (Python's "$" matches before a last newline; each pattern ends "$(?!\n)").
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


def _patterns(schema: object) -> list[str]:
    if isinstance(schema, dict):
        return ([schema["pattern"]] if isinstance(schema.get("pattern"), str) else []) + [
            p for v in schema.values() for p in _patterns(v)]
    return [p for v in schema for p in _patterns(v)] if isinstance(schema, list) else []


def test_every_pattern_of_the_wire_and_of_the_configs_ends_the_way_that_refuses_a_last_newline() -> None:
    # the shipped JSON Schemas (every wire type), and the files and configs people write
    found = [p for f in sorted((ROOT / "schemas" / "json").glob("*.json")) for p in _patterns(json.loads(f.read_text()))]
    for kind in (DeploymentFile, Ros2BridgeConfig, PeerConfig):
        found += _patterns(msgspec.json.schema(kind))
    assert len(found) > 300  # Name alone stands in most wire types
    bare = sorted({p for p in found if not p.endswith("$(?!\\n)")})
    assert bare == [], f"patterns a value with a newline at its end passes: {bare}"
