"""Every pair of a deployment's peers linked before the mission clock starts: real peers,
each its own process, under the shipped profile and under one whose peers cannot find
each other (gossip off: each links to the launcher alone)."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh

from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.failures import LaunchError
from opportune.components.launcher.launch import Launch
from opportune.components.runtime.session import open_session
from opportune.schemas.codec import decode
from opportune.schemas.common import Error
from opportune.schemas.records import Heard
from tests.conftest import close_and_show
from tests.integration.conftest import LAYERS

PEERS = {"scheduler", "subtask", "task", "user"}


def _ask(session: zenoh.Session, key: str, payload: bytes | None) -> list[zenoh.Reply]:
    return list(session.get(key, payload=payload, timeout=5.0, consolidation=zenoh.ConsolidationMode.NONE))


def test_each_peer_says_it_hears_every_other_and_refuses_a_malformed_ask():
    launch = Launch(load_deployment(LAYERS), robot="mesh-whole", port=0, echo=None)
    try:
        launch.start()  # returns only once every pair is linked (or raises)
        with open_session("client", connect=[launch.endpoint]) as session:
            replies = _ask(session, launch.keys.heard(), None)  # an empty query asks too
            answers = {a.peer: set(a.heard) for a in (decode(r.ok.payload.to_bytes(), Heard) for r in replies if r.ok)}
            assert set(answers) == PEERS
            for peer, heard in answers.items():
                assert heard >= PEERS, f"{peer} hears only {sorted(heard)}"
            bad = _ask(session, launch.keys.heard("task"), b"{not json")
            assert len(bad) == 1 and bad[0].err is not None
            error = decode(bad[0].err.payload.to_bytes(), Error)
            assert error.code == "malformed_json"
            again = _ask(session, launch.keys.heard("task"), None)  # it goes on answering
            ok = again[0].ok
            assert ok is not None and decode(ok.payload.to_bytes(), Heard).peer == "task"
        assert launch.check() is None
    finally:
        close_and_show(launch)


@pytest.mark.slow
def test_peers_that_cannot_link_are_restarted_once_then_named_in_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    profile = tmp_path / "no-gossip.json5"
    profile.write_text(
        '{ mode: "peer", scouting: { multicast: { enabled: false }, gossip: { enabled: false } },'
        ' listen: { endpoints: ["tcp/127.0.0.1:0"] }, connect: { endpoints: [] } }'
    )
    text = LAYERS.read_text().replace("record = false", f'record = false\nzenoh = "{profile}"')
    path = tmp_path / "deployment.toml"
    path.write_text(text)
    launch = Launch(load_deployment(path), robot="mesh-cut", port=0, echo=None, mesh_timeout_s=4.0)
    try:
        with pytest.raises(LaunchError) as caught:
            launch.start()
        message = str(caught.value)
        assert "not all linked after 4 s" in message and str(profile) in message
        for peer in PEERS:  # every peer hears none of the others
            line = next(x for x in message.splitlines() if x.strip().startswith(f"peer {peer} does not hear"))
            assert set(line.split(" does not hear ")[1].split(", ")) == PEERS - {peer}
        assert launch.clock is None  # the mission never started
        said = capsys.readouterr().err  # the launcher's own lines
        assert "peers not all linked (scheduler does not hear subtask, task, user;" in said
        assert "restarting peer user" in said  # in most pairs, as every peer is; the latest of them
    finally:
        close_and_show(launch)
