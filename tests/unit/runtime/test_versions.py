"""The wire says its version (schemas/version.py): every put, query and reply carries the release
that sent it, and what a peer of another release cannot read is refused naming both versions."""

from __future__ import annotations

import tomllib
from pathlib import Path
from types import SimpleNamespace

from opportune.components.layer.testing import FakeQuery, FakeSample, FakeSession
from opportune.components.runtime.wire import Answerer, Asker
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError, encode
from opportune.schemas.common import Error
from opportune.schemas.requests import Rejected, Submit, UserReply
from opportune.schemas.version import ATTACHMENT, EARLIER, VERSION, version_of
from tests.unit.cores import COFFEE

ROOT = Path(__file__).resolve().parents[3]
NEW_SUBMIT = encode(Submit(request=COFFEE, request_id="r-1"))


def test_the_wire_version_is_the_release():
    assert tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"] == VERSION
    assert version_of(ATTACHMENT) == VERSION
    assert version_of(None) == EARLIER


def test_a_request_of_another_release_that_does_not_decode_names_both_versions():
    answerer = Answerer("opportune/r/srv/user", topics.USER_SERVICE)
    future = b'{"type": "submit", "request": ' + encode(COFFEE) + b', "priority_class": "gold"}'
    query = FakeQuery(FakeSession(), "opportune/r/srv/user", future, attachment=b"opportune 0.4.0")
    try:
        answerer.request(query)  # type: ignore[arg-type]  # a fake query, the parts the answerer reads
    except DecodeError as exc:
        assert exc.error.code == "invalid_field" and "priority_class" in exc.error.where
        assert "Opportune 0.4.0" in exc.error.detail and f"this peer {VERSION}" in exc.error.detail
    else:
        raise AssertionError("a field this version does not know was read")
    # the same fault from a peer of this release says no versions: the field is the news
    same = FakeQuery(FakeSession(), "opportune/r/srv/user", future)
    try:
        answerer.request(same)  # type: ignore[arg-type]
    except DecodeError as exc:
        assert "Opportune" not in exc.error.detail
    # what an older peer sends, with no version attached, reads as before
    older = FakeQuery(FakeSession(), "k", encode(Submit(request=COFFEE)), attachment=None)
    assert answerer.request(older).request == COFFEE  # type: ignore[arg-type]


def _reply(value: object, attachment: bytes | None, ok: bool = True) -> SimpleNamespace:
    sample = FakeSample("opportune/r/srv/user", encode(value), attachment=attachment)
    return SimpleNamespace(ok=sample if ok else None, err=None if ok else sample)


def test_an_older_peer_refusing_a_new_field_is_said_with_both_versions():
    asker: Asker[UserReply] = Asker(FakeSession(), "opportune/r/srv/user", topics.USER_SERVICE)  # type: ignore[arg-type]
    # what a 0.2.0 user layer answers a submit with a request id: the field is unknown to it
    old = Rejected(errors=[Error(code="invalid_field", detail="Object contains unknown field `request_id`",
                                 where="$.request_id")])  # fmt: skip
    answer = asker.read(_reply(old, None))  # type: ignore[arg-type]
    assert isinstance(answer, Rejected)
    assert f"Opportune {EARLIER}, this peer {VERSION}" in answer.errors[0].detail
    # a refusal that has nothing to do with versions is left as it came
    full = Rejected(errors=[Error(code="pool_full", detail="the robot already holds 100 tasks", where="task")])
    assert asker.read(_reply(full, None)) == full  # type: ignore[arg-type]
    # a reply of this release that does not decode is a bad reply, and says no versions
    bad = asker.read(_reply({"type": "accepted"}, ATTACHMENT))  # type: ignore[arg-type]
    assert isinstance(bad, Error) and bad.code == "bad_reply" and "Opportune" not in bad.detail
    newer = asker.read(_reply({"type": "accepted", "task_id": "t1", "queue": 3}, b"opportune 0.4.0"))  # type: ignore[arg-type]
    assert isinstance(newer, Error) and "Opportune 0.4.0" in newer.detail and VERSION in newer.detail
