"""The wire contract held by real peers: a deployment, a layer from a module
Opportune does not ship attached to it, a plain Zenoh client sending it every
kind of bad input, and then the recording read back by the official MCAP
reader: every message on every channel (the attached layer's included) fits
its channel's JSON Schema."""

from __future__ import annotations

import json
import re
import signal
from pathlib import Path

import jsonschema
import msgspec
import pytest
from mcap.reader import make_reader

from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.runtime.session import open_session, wait_alive
from opportune.schemas import topics
from opportune.schemas.codec import decode
from opportune.schemas.common import Error
from opportune.schemas.requests import Accepted, Submit
from opportune.schemas.task import TaskRequest
from tests.conftest import ROOT, close_and_show, until
from tests.integration.layers import third_party_layers
from tests.integration.programs import Program

pytestmark = pytest.mark.slow  # every test here starts processes

DEEP = b"[" * 100_000 + b"]" * 100_000
GOOD = {"type": "GoTo", "owner": "Grace", "latest_end_s": 3600, "params": {"room": "Lab"}}
BAD_REQUESTS: dict[str, bytes] = {
    "misspelt field": json.dumps({"type": "submit", "request": {**GOOD, "prority": 50}}).encode(),
    "unknown top field": json.dumps({"type": "submit", "request": GOOD, "urgent": True}).encode(),
    "bad json": b'{"type": "submit", "request": {',
    "not utf-8": b'{"type": "submit", "request": {"type": "\xff\xfe"}}',
    "deep unknown": b'{"type": "submit", "zz": ' + DEEP + b"}",
    "deep known": b'{"type": "submit", "request": {"type": "GoTo", "params": {"a": ' + DEEP + b"}}}",
    "10 MB string": json.dumps({"type": "submit", "request": {**GOOD, "owner": "x" * 10_000_000}}).encode(),
    "empty": b"",
}


def _deployment(tmp_path: Path) -> Path:
    """The test layers with a recorder (it writes to recordings/ of the test's folder)."""
    text = (ROOT / "tests" / "fixtures" / "layers.toml").read_text().replace("record = false", "record = true")
    path = tmp_path / "contract.toml"
    path.write_text(text)
    return path


def test_every_message_of_a_recording_fits_its_channels_schema_after_bad_clients(tmp_path):
    robot = "it-contract"
    launch = Launch(load_deployment(_deployment(tmp_path)), robot=robot, port=0, echo=None)
    attach = None
    try:
        launch.start()
        assert launch.session is not None and launch.clock is not None
        file, env = third_party_layers(tmp_path)  # docs/layers.md's move counter, and the navigation layer
        attach = Program.opportune("attach", file, "--robot", robot, "--connect", launch.endpoint,
                         "--speed", str(launch.speed), env=env)  # fmt: skip
        assert wait_alive(launch.session, launch.keys.alive("moves"), 30), attach.text
        base = launch.keys.base
        with open_session("client", connect=[launch.endpoint]) as outsider:  # a plain Zenoh program
            for peer in ("user", "task", "scheduler", "moves"):  # its routes to them are known once it sees them
                assert wait_alive(outsider, launch.keys.alive(peer), 10), peer
            # 1. every bad request gets an error reply that names the place, on every service
            for service in ("srv/user", "srv/tasks", "srv/solve", "schema/example.Moves"):
                for what, payload in BAD_REQUESTS.items():
                    replies = list(outsider.get(f"{base}/{service}", payload=payload, timeout=10))
                    assert len(replies) == 1, f"{service}, {what}: {len(replies)} replies"
                    (reply,) = replies
                    answer = reply.ok if reply.ok is not None else reply.err
                    assert answer is not None, f"{service}, {what}: a reply with neither a sample nor an error"
                    body = answer.payload.to_bytes()
                    if reply.ok is not None:  # the user layer says "rejected" in its own reply type
                        assert service == "srv/user" or (service.startswith("schema/") and what == "empty"), what
                        if service == "srv/user":
                            error = msgspec.json.decode(body)["errors"][0]
                            assert error["code"] in ("invalid_field", "malformed_json") and error["where"], what
                        continue
                    error = decode(body, Error)
                    assert error.code in ("invalid_field", "malformed_json") and error.where.startswith("$"), what
                    if what == "misspelt field" and service == "srv/user":
                        assert error.where == "$.request.prority"
            # 2. junk published on the keys peers and the attached layer listen to, or publish
            for key in ("data/state", "data/command", "data/nav/pose", "data/moves", "data/user/request", "data/x"):
                for payload in (b"{not json", b'{"t_s": 1, "arrivals": "many"}', b"\xff\xfe"):
                    outsider.put(f"{base}/{key}", payload)
            # 3. a valid request through the same plain client: it is recorded as it decoded
            request = msgspec.convert({**GOOD, "latest_end_s": launch.clock.now_s() + 3600}, TaskRequest)
            submit = msgspec.json.encode(Submit(request=request))
            (reply,) = list(outsider.get(f"{base}/srv/user", payload=submit, timeout=10))
            assert reply.ok is not None, reply.err
            accepted = decode(reply.ok.payload.to_bytes(), Accepted)
        # the robot goes to the Lab through the attached navigation layer, the counter counts it
        with launch.session.declare_subscriber(f"{base}/data/moves") as moves:
            counted: list[int] = [0]

            def arrived() -> bool:
                while (sample := moves.try_recv()) is not None:
                    counted.append(json.loads(sample.payload.to_bytes())["arrivals"])
                return counted[-1] >= 1

            until(f"the move of {accepted.task_id} counted", arrived, 60, give_up=True)
            assert counted[-1] == 1, f"the move of {accepted.task_id} was not counted; {attach.text}"
        # every peer is still up: no input escaped one
        assert launch.check() is None
    finally:
        if attach is not None:
            attach.stop(signal.SIGTERM, 20)
        close_and_show(launch)

    (recording,) = (tmp_path / "recordings").glob("*.mcap")
    channels: dict[str, str] = {}
    refused: list[dict] = []
    with open(recording, "rb") as f:
        reader = make_reader(f)
        validators: dict[int, jsonschema.Draft202012Validator] = {}
        for schema, channel, message in reader.iter_messages():
            assert schema is not None and schema.encoding == "jsonschema", f"{channel.topic} has no schema"
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            document = json.loads(message.data)
            validators[schema.id].validate(document)  # raises, naming the message, if it does not fit
            channels[channel.topic] = schema.name
            if schema.name == topics.REFUSED.schema:
                refused.append(document)
    # the attached layer's own topic is there, with its own schema, told over Zenoh
    assert channels[f"{base}/data/moves"] == "example.Moves"
    # the bad requests and the junk are on record as refused (size, not bytes), the valid one as decoded
    assert any(r["key"] == f"{base}/srv/user" and r["error"]["where"] == "$.request.prority" for r in refused)
    assert any(r["key"] == f"{base}/data/moves" for r in refused)
    assert any(r["key"] == f"{base}/data/x" and r["error"]["code"] == "no_schema" for r in refused)
    assert max(r["size_bytes"] for r in refused) > 10_000_000
    assert all(len(json.dumps(r)) < 5_000 for r in refused)
    assert re.search(r"data/user/request$", next(t for t in channels if t.endswith("data/user/request")))
    assert channels[f"{base}/data/user/request"] == "opportune.UserRequest"


@pytest.fixture(autouse=True)
def _no_stray_journal(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the task layer's journal goes to this test's folder
