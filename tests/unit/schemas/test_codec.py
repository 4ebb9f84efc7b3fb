"""The typed decoders (schemas/codec.py): any bytes give a value or an error that says what and where; a
message broken in one place, an unknown field anywhere, oversized lists refused with their field; tagged
unions round trip; old payloads still decode."""

from __future__ import annotations

import json
import re
from typing import Any

import msgspec
import msgspec.inspect as mi
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from opportune.components.bench.fuzz.payloads import BY_SCHEMA, EXAMPLES, broken, garbage
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.commands import InterruptSubtask, StartSubtask, SubtaskCommand
from opportune.schemas.common import Error
from opportune.schemas.registry import TYPES
from opportune.schemas.requests import Submit, UserRequest
from opportune.schemas.solve import SolveRequest
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask, TaskRequest

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner, max_size=4),
    max_leaves=20,
)


def _decodes_or_fails_cleanly(data: bytes, kind: Any) -> Any:
    try:
        value = decode(data, kind)
    except DecodeError as exc:
        assert isinstance(exc.error, Error) and exc.error.code in ("invalid_field", "malformed_json")
        assert exc.error.detail  # says what
        # and the error is a valid Error itself: a huge bad value does not make it too long to send
        assert decode(encode(exc.error), Error) == exc.error
        return None
    # what decodes is a valid message: it encodes and decodes to itself
    assert decode(encode(value), kind) == value
    return value


def _subtask():

    return Subtask(id="a", task_id="a", type="Visit", owner="o", start_location="Lab", end_location="Lab",
                   earliest_start_s=0, latest_end_s=60, priority=1, operation_s=60)  # fmt: skip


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


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@FAST
@given(data=st.binary(max_size=200))
def test_random_bytes_decode_to_a_clean_error(name, data):
    _decodes_or_fails_cleanly(data, EXAMPLES[name][0])


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@FAST
@given(doc=JSON)
def test_random_json_decodes_to_a_clean_error_or_a_valid_message(name, doc):
    _decodes_or_fails_cleanly(json.dumps(doc).encode(), EXAMPLES[name][0])


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@FAST
@given(data=st.data())
def test_a_valid_message_broken_in_one_place_is_a_clean_error(name, data):
    kind, example = EXAMPLES[name]
    doc = broken(msgspec.to_builtins(example), data.draw(st.randoms(use_true_random=False)))
    value = _decodes_or_fails_cleanly(json.dumps(doc).encode(), kind)
    if value is None:
        with pytest.raises(DecodeError) as info:
            decode(json.dumps(doc).encode(), kind)
        # a field's fault names its place; only a document that is no object at all has none
        assert info.value.error.where.startswith("$") or not isinstance(doc, dict) or info.value.error.detail


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@FAST
@given(rng=st.randoms(use_true_random=False))
def test_garbage_is_a_clean_error(name, rng):
    _decodes_or_fails_cleanly(garbage(rng), EXAMPLES[name][0])


def test_the_errors_say_where():
    bad = msgspec.to_builtins(EXAMPLES["SolveRequest"][1])
    bad["subtasks"][0]["priority"] = 10**12
    with pytest.raises(DecodeError) as info:
        decode(json.dumps(bad).encode(), SolveRequest)
    assert info.value.error.where == "$.subtasks[0].priority"
    with pytest.raises(DecodeError) as info:
        decode(b'{"type": "teleport", "subtask_id": "a", "t_s": 0}', SubtaskCommand)
    assert "teleport" in info.value.error.detail and info.value.error.where == "$.type"


@pytest.mark.parametrize(
    ("kind", "payload", "field"),
    [
        (RobotState, {"location": "Home", "held_objects": [f"o{k}" for k in range(5000)]}, "held_objects"),
        (TaskRequest, {"type": "GoTo", "owner": "Ann", "latest_end_s": 9,
                       "params": {f"p{k}": "x" for k in range(100)}}, "params"),  # fmt: skip
    ],
)
def test_an_oversized_list_is_refused_with_its_field(kind, payload, field):
    with pytest.raises(DecodeError) as caught:
        decode(json.dumps(payload).encode(), kind)
    assert field in caught.value.error.where and "length" in caught.value.error.detail


def test_tagged_unions_round_trip():
    req = TaskRequest(type="GoTo", owner="Alice", latest_end_s=600, params={"room": "Lab"})
    assert decode(encode(Submit(request=req)), UserRequest) == Submit(request=req)
    cmd = InterruptSubtask(subtask_id="a.b", t_s=5, reason="VIP")
    assert decode(encode(cmd), SubtaskCommand) == cmd
    assert json.loads(encode(cmd))["type"] == "interrupt"
    assert isinstance(
        decode(
            b'{"type":"start","subtask":' + encode(_subtask()) + b',"t_s":0,"expected_end_s":60}',
            SubtaskCommand,
        ),
        StartSubtask,
    )


@pytest.mark.parametrize(
    ("payload", "code", "where"),
    [
        (b"{not json", "malformed_json", "$"),
        (
            b'{"type":"submit","request":{"type":"GoTo","owner":"A","latest_end_s":"x"}}',
            "invalid_field",
            "$.request.latest_end_s",
        ),
        (
            b'{"type":"submit","request":{"type":"GoTo","owner":"A","latest_end_s":-1}}',
            "invalid_field",
            "$.request.latest_end_s",
        ),
        (b'{"type":"launch"}', "invalid_field", "$.type"),
        (b'{"type":"submit","request":{"type":"GoTo","owner":"A"}}', "invalid_field", "$.request"),
        (
            b'{"type":"submit","request":{"type":"' + b"x" * 100 + b'","owner":"A","latest_end_s":5}}',
            "invalid_field",
            "$.request.type",
        ),
        (
            b'{"type":"submit","request":{"type":"GoTo","owner":"A","latest_end_s":5,"priority":99999999999999999999}}',
            "invalid_field",
            "$.request.priority",
        ),
    ],
)
def test_bad_payloads_say_what_and_where(payload, code, where):
    with pytest.raises(DecodeError) as info:
        decode(payload, UserRequest)
    assert info.value.error.code == code
    assert info.value.error.where == where


def test_struct_defaults_keep_old_payloads_decodable():
    old = {"type": "GoTo", "owner": "A", "latest_end_s": 60}
    assert msgspec.convert(old, TaskRequest).params == {}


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
