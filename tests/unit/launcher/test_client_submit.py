"""The command line's submit (components/launcher/client.py): sent again with the same request id
while no answer comes, and sent without it to a user layer of 0.2.0, which knows no request id."""

from __future__ import annotations

from datetime import UTC
from typing import Any

from opportune.components.launcher.client import Client
from opportune.components.runtime.wire import _versioned
from opportune.schemas.common import Error
from opportune.schemas.requests import Accepted, Rejected, Submit
from opportune.schemas.version import EARLIER
from tests.unit.cores import COFFEE

NO_ANSWER = Rejected(errors=[Error(code="no_answer", detail="no answer within 10.0 s", where="srv/user")])


def _client(answers: list[Any], profile: str = "client") -> tuple[Client, list[Submit]]:
    client = Client("r", ["tcp/127.0.0.1:1"], profile=profile, identity="nurse-station")
    sent: list[Submit] = []

    def ask(topic: Any, request: Any, timeout_s: float | None = None) -> Any:
        sent.append(request)
        return answers.pop(0)

    client._ask = ask  # type: ignore[method-assign]
    return client, sent


def test_a_submit_with_no_answer_is_sent_again_with_the_same_id():
    client, sent = _client([NO_ANSWER, NO_ANSWER, Accepted(task_id="t4-DeliverDrink")])
    assert client.submit(COFFEE, "req-9", attempts=3) == Accepted(task_id="t4-DeliverDrink")
    assert sent == [Submit(request=COFFEE, request_id="req-9")] * 3
    client, sent = _client([NO_ANSWER, NO_ANSWER])
    assert client.submit(COFFEE, "req-9", attempts=2) == NO_ANSWER  # no more than asked for
    refused = Rejected(errors=[Error(code="window_over", detail="over", where="x")])
    client, sent = _client([refused])
    assert client.submit(COFFEE, "req-9", attempts=3) == refused and len(sent) == 1  # an answer: not sent again


def test_under_a_security_profile_the_client_is_its_identity():
    client, sent = _client([Accepted(task_id="t1-DeliverDrink")], profile="secure-client")
    client.submit(COFFEE, "req-1")
    assert sent[0].client == "nurse-station"
    client, sent = _client([Accepted(task_id="t1-DeliverDrink")])
    client.submit(COFFEE, "req-1")
    assert sent[0].client is None


def test_a_user_layer_of_0_2_0_gets_the_submit_without_a_request_id(capsys):
    # what a 0.2.0 user layer answers, as this release's asker reads it (no version attached)
    old = _versioned(Rejected(errors=[Error(code="invalid_field", detail="Object contains unknown field `request_id`",
                                            where="$.request_id")]), EARLIER)  # fmt: skip
    client, sent = _client([old, Accepted(task_id="t2-DeliverDrink")])
    assert client.submit(COFFEE, "req-2", attempts=3) == Accepted(task_id="t2-DeliverDrink")
    assert sent == [Submit(request=COFFEE, request_id="req-2"), Submit(request=COFFEE)]
    assert "0.2.0 or earlier and knows no request id" in capsys.readouterr().err
    # the same refusal from a peer of this release is a refusal, not an old peer: not sent again
    same = Rejected(errors=[Error(code="invalid_field", detail="Object contains unknown field `request_id`",
                                  where="$.request_id")])  # fmt: skip
    client, sent = _client([same])
    assert client.submit(COFFEE, "req-2") == same and len(sent) == 1


def test_the_command_lines_service_window_reaches_the_request():
    """``--serve-from``/``--serve-by`` are the request's window on the service start; a time that
    does not read is refused naming the option, with the other faults."""
    import pytest

    from opportune.components.cli import _parser
    from opportune.components.errors import InputError
    from opportune.components.launcher.clients import request_of, said_request

    base = ["submit", "Escort", "--owner", "Heidi", "--param", "person=Bob", "--param", "from=Lobby",
            "--param", "to=Lab", "--window", "0:3600"]  # fmt: skip
    args = _parser().parse_args([*base, "--serve-from", "+600", "--serve-by", "+900"])
    request = request_of(args, lambda: 100.0, None)
    assert (request.earliest_service_s, request.latest_service_s) == (700, 1000)
    assert "served from" in said_request(request, None) and "served by" in said_request(request, None)
    plain = request_of(_parser().parse_args(base), lambda: 100.0, None)
    assert (plain.earliest_service_s, plain.latest_service_s) == (None, None)
    with pytest.raises(InputError) as exc:
        request_of(_parser().parse_args([*base, "--serve-from", "soon"]), lambda: 100.0, None)
    assert [(e.code, e.where) for e in exc.value.errors] == [("bad_window", "--serve-from")]


def test_a_bad_value_is_refused_naming_its_option_not_a_json_path():
    """A value the request refuses (a priority below 1) names the option it came from, and a
    reversed window is refused at ``--window`` before it is sent, whatever now is."""
    import pytest

    from opportune.components.cli import _parser
    from opportune.components.errors import InputError
    from opportune.components.launcher.clients import request_of

    base = ["submit", "GoTo", "--owner", "Ann", "--param", "room=Lab"]
    with pytest.raises(InputError) as exc:
        request_of(_parser().parse_args([*base, "--window", "0:3600", "--priority", "-3"]), lambda: 100.0, None)
    [error] = exc.value.errors
    assert (error.code, error.where) == ("invalid_field", "--priority") and "$." not in error.detail
    for window in ("+1800:+900", "+900:+0", "2000:1000"):
        with pytest.raises(InputError) as exc:
            request_of(_parser().parse_args([*base, "--window", window]), lambda: 100.0, None)
        [error] = exc.value.errors
        assert (error.code, error.where) == ("reversed_window", "--window"), window
        assert "before it starts" in error.detail
    # a window wholly before mission time 0 (whose start is clamped to 0) is over, not reversed
    from datetime import datetime

    from opportune.components.runtime.timeofday import MissionDay

    day = MissionDay(origin=datetime(2026, 12, 24, 10, 0, tzinfo=UTC).timestamp(), timezone="UTC")
    with pytest.raises(InputError) as exc:
        request_of(_parser().parse_args([*base, "--window", "08:00-09:00"]), lambda: 0.0, day)
    assert [(e.code, e.where) for e in exc.value.errors] == [("window_over", "--window")]


def test_a_broken_request_is_bad_input_whether_or_not_a_deployment_runs(tmp_path, monkeypatch):
    """A --file that does not decode, or a bad --request-id, is said (exit 2) before any deployment
    is looked for: with none running it was "no deployment is running here" (exit 3)."""
    import pytest

    from opportune.components.cli import _parser
    from opportune.components.errors import InputError, Unreachable
    from opportune.components.launcher.clients import _submit

    monkeypatch.setenv("OPPORTUNE_RUNTIME_DIR", str(tmp_path / "run"))  # nothing runs here
    for var in ("OPPORTUNE_CONNECT", "OPPORTUNE_ROBOT"):
        monkeypatch.delenv(var, raising=False)
    broken = tmp_path / "request.json"
    broken.write_text('{"type": "GoTo", ')
    for extra in (["--file", str(broken)], ["GoTo", "--owner", "Ann", "--by", "+5m", "--request-id", "a b"]):
        with pytest.raises(InputError) as exc:
            _submit(_parser().parse_args(["submit", *extra]))
        assert not isinstance(exc.value, Unreachable), exc.value.errors
        assert exc.value.errors[0].where.startswith((str(broken), "--request-id")), exc.value.errors
    with pytest.raises(Unreachable):  # a good request: then the deployment is looked for
        _submit(_parser().parse_args(["submit", "GoTo", "--owner", "Ann", "--by", "+5m"]))


def test_a_cancel_of_what_cannot_be_a_task_id_is_bad_input_before_any_deployment_is_asked(tmp_path, monkeypatch):
    """``opportune cancel 'bad id!'`` is exit 2 naming the argument; it went to the user layer, whose
    refusal (exit 4) said a JSON path and a regular expression."""
    import pytest

    from opportune.components.cli import _parser
    from opportune.components.errors import InputError, Unreachable
    from opportune.components.launcher.clients import _cancel

    monkeypatch.setenv("OPPORTUNE_RUNTIME_DIR", str(tmp_path / "run"))  # nothing runs here
    for var in ("OPPORTUNE_CONNECT", "OPPORTUNE_ROBOT"):
        monkeypatch.delenv(var, raising=False)
    with pytest.raises(InputError) as exc:
        _cancel(_parser().parse_args(["cancel", "bad id!"]))
    assert not isinstance(exc.value, Unreachable)
    [error] = exc.value.errors
    assert (error.code, error.where) == ("invalid_field", "task") and "is not a task id" in error.detail
    with pytest.raises(Unreachable):  # an id that may be a task's: then the deployment is asked
        _cancel(_parser().parse_args(["cancel", "t2-GoTo"]))
