"""The wire contract as code: the topic table, strict types, one closed set of
error codes, total decoding, and the docs made from (or checked against) the code."""

from __future__ import annotations

import re
from typing import Any

import msgspec
import msgspec.inspect as mi
import pytest

from opportune.components.bench.fuzz.payloads import BY_SCHEMA
from opportune.components.launcher.deployment import CONFIG_TYPES, config_type
from opportune.components.layer.keys import WRITES
from opportune.components.navigation.peer import NavigationConfig
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import ERROR_CODES
from opportune.schemas.registry import TYPES
from tests.conftest import ROOT, structs_in


def _struct_places(value: Any, info: mi.Type, path: str) -> list[str]:
    """The JSON path of every object in ``value`` that is a Struct (not a free map), deepest too."""
    if isinstance(info, mi.Metadata):
        info = info.type
    if isinstance(info, mi.UnionType):
        for option in info.types:
            if isinstance(option, mi.NoneType) and value is None:
                return []
        structs = [t for t in info.types if isinstance(t, mi.StructType)]
        if isinstance(value, dict) and structs:
            tagged = [t for t in structs if t.tag is None or value.get(t.tag_field) == t.tag]
            return _struct_places(value, tagged[0], path) if tagged else []
        others = [t for t in info.types if not isinstance(t, mi.StructType | mi.NoneType)]
        return _struct_places(value, others[0], path) if others else []
    if isinstance(info, mi.StructType):
        places = [path]
        for f in info.fields:
            if f.encode_name in value:
                places += _struct_places(value[f.encode_name], f.type, f"{path}.{f.encode_name}")
        return places
    if isinstance(info, mi.ListType) and isinstance(value, list):
        return [p for k, item in enumerate(value) for p in _struct_places(item, info.item_type, f"{path}[{k}]")]
    if isinstance(info, mi.DictType) and isinstance(value, dict):
        return [p for k, item in value.items() for p in _struct_places(item, info.value_type, f"{path}.{k}")]
    return []


def _put(doc: Any, path: str, key: str) -> Any:
    """``doc`` with an unknown field ``key`` added to the object at ``path``."""
    doc = msgspec.json.decode(msgspec.json.encode(doc))
    node = doc
    for step in re.findall(r"\.([^.\[]+)|\[(\d+)\]", path.removeprefix("$")):
        node = node[step[0]] if step[0] else node[int(step[1])]
    node[key] = 1
    return doc


CASES = [(name, k) for name, values in sorted(BY_SCHEMA.items()) for k in range(len(values))]


def test_every_schema_has_valid_examples_and_every_topic_a_registered_type():
    assert set(BY_SCHEMA) == set(TYPES)
    for topic in topics.TOPICS:
        assert TYPES[topic.schema] is topic.message, topic.name
        if topic.kind == "queryable":
            assert TYPES[topic.reply_schema] is topic.reply, topic.name


@pytest.mark.parametrize(("schema", "k"), CASES)
def test_an_unknown_field_anywhere_in_a_wire_type_is_refused_with_its_place(schema, k):
    kind = TYPES[schema]
    value = BY_SCHEMA[schema][k]
    doc = msgspec.to_builtins(value)
    assert decode(encode(value), kind) == value  # the example is valid as it is
    places = _struct_places(doc, mi.type_info(kind), "$")
    assert places and places[0] == "$"
    for place in places:
        with pytest.raises(DecodeError) as info:
            decode(msgspec.json.encode(_put(doc, place, "prority")), kind)
        assert info.value.error.code == "invalid_field"
        assert info.value.error.where == f"{place}.prority", (schema, place)


def test_a_misspelt_priority_in_a_submit_is_refused_not_defaulted():
    from opportune.schemas.requests import UserRequest

    payload = b'{"type":"submit","request":{"type":"GoTo","owner":"A","latest_end_s":900,"prority":50}}'
    with pytest.raises(DecodeError) as info:
        decode(payload, UserRequest)
    assert (info.value.error.code, info.value.error.where) == ("invalid_field", "$.request.prority")


@pytest.mark.parametrize(
    "payload",
    [
        b"{not json",
        b"\xff\xfe\x00garbage",
        b'{"type":"submit","request":{"type":"\xff\xfe"}}',
        b'{"type":"submit","zz":' + b"[" * 100_000 + b"]" * 100_000 + b"}",
        b'{"type":"submit","request":{"type":"GoTo","owner":"A","latest_end_s":9,"params":{"a":'
        + b"[" * 100_000
        + b"]" * 100_000
        + b"}}}",
        b'{"type":"submit","request":{"type":"GoTo","owner":"' + b"x" * 10_000_000 + b'","latest_end_s":9}}',
        b"",
    ],
    ids=["bad-json", "not-utf8", "not-utf8-string", "deep-unknown", "deep-known", "10MB-string", "empty"],
)
def test_decoding_any_bytes_gives_a_value_or_an_error_with_a_place(payload):
    from opportune.schemas.requests import UserRequest

    for kind in TYPES.values():
        with pytest.raises(DecodeError) as info:
            decode(payload, kind)
        error = info.value.error
        assert error.code in ("malformed_json", "invalid_field") and error.where.startswith("$")
        assert len(error.detail) <= 2000
    with pytest.raises(DecodeError):
        decode(payload, UserRequest)


def test_every_config_type_is_strict_nested_ones_too():
    for kind in [*CONFIG_TYPES, "layer"]:
        config = NavigationConfig if kind == "layer" else config_type(kind)
        for struct in structs_in(mi.type_info(config)):
            assert struct.forbid_unknown_fields, f"{config.__name__}: {struct.cls.__name__}"


def test_every_wire_type_is_strict_nested_ones_too():
    for name, kind in TYPES.items():
        for struct in structs_in(mi.type_info(kind)):
            assert struct.forbid_unknown_fields, f"{name}: {struct.cls.__name__}"


def test_a_partial_options_table_overrides_only_what_it_names_and_an_unknown_option_is_refused(tmp_path):
    from opportune.components.errors import InputError
    from opportune.components.launcher.deployment import load_deployment

    base = 'robot = "r"\nrecord = false\n[[peers]]\nname = "task"\nkind = "task"\n'
    path = tmp_path / "d.toml"
    path.write_text(base + "config = { options = { time_limit_s = 5.0 } }\n")
    (task,) = load_deployment(path).file.peers
    from opportune.components.launcher.deployment import peer_config

    options = peer_config(load_deployment(path), task, hub=0, speed=1).options  # type: ignore[attr-defined]
    assert (options.time_limit_s, options.gap) == (5.0, 0.05)  # the peer's gap kept, not the type's 0.0
    path.write_text(base + "config = { options = { time_limit = 2.0 } }\n")
    with pytest.raises(InputError) as err:
        load_deployment(path)
    (error,) = err.value.errors
    assert error.code == "invalid_field" and error.where.endswith("peers[0].config, options.time_limit"), error


def test_the_layers_roles_agree_with_the_topic_table():
    """Each built-in peer kind writes only what its rows say it writes, and reads what they say it reads."""
    for kind in CONFIG_TYPES:
        config = config_type(kind)
        for role, use in getattr(config, "ROLES", {}).items():
            topic = use.topic
            if use.how == "watch":
                continue
            side = topic.writers if use.how in WRITES else topic.readers
            assert kind in side, f"{kind}.{role} {use.how}s {topic.name}, but the table lists {side}"


def test_every_error_code_is_documented_and_every_documented_code_exists():
    text = (ROOT / "docs" / "errors.md").read_text()
    first_cells = re.findall(r"^\| ([^|]+) \|", text, re.M)  # the code column of every table row
    documented = {code for cell in first_cells for code in re.findall(r"`([a-z_]+)`", cell)}
    assert ERROR_CODES - documented == set(), "codes missing from docs/errors.md"
    assert documented - ERROR_CODES == set(), "docs/errors.md lists codes the code does not have"


def test_every_code_in_the_code_is_one_of_the_closed_set():
    used: set[str] = set()
    for path in [*(ROOT / "components").rglob("*.py"), *(ROOT / "schemas").rglob("*.py")]:
        used |= set(re.findall(r"\bcode=\"([a-z_]+)\"", path.read_text()))
    assert used - ERROR_CODES == set()


def test_the_key_table_in_the_architecture_doc_is_the_topic_tables():
    text = (ROOT / "docs" / "architecture.md").read_text()
    begin, end = "<!-- topics: begin (made by opportune schema) -->\n", "<!-- topics: end -->"
    assert begin in text and end in text
    assert text.split(begin, 1)[1].split(end, 1)[0] == topics.markdown(), "run `opportune schema`"
