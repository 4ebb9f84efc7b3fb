"""``opportune foxglove`` against a running deployment, seen by a plain WebSocket
client speaking Foxglove's protocol (the subprotocol ``foxglove.sdk.v1`` that
foxglove-sdk 0.30 accepts, the ws-protocol v1 messages): the channels are
advertised, with the wire's schemas and Foxglove's well-known ones, and their
messages arrive as the robot works.

A client must be ready to subscribe again: foxglove-sdk sends a channel's
advertisement before it enters the channel in that client's table, so a
subscribe sent the moment the advertisement arrives can be refused with a
status "Unknown channel ID: N" (seen about once in three runs here, always on
the channel advertised last).  The client below does what the protocol allows:
it subscribes to that channel again when told so.
"""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import threading

import pytest

from opportune.schemas.requests import Accepted
from opportune.schemas.task import TaskRequest
from tests.conftest import until

pytestmark = pytest.mark.slow  # every test here starts processes

websockets = pytest.importorskip("websockets.sync.client", reason="pip install 'opportune[dashboard]'")
pytest.importorskip("foxglove", reason="foxglove-sdk: pip install 'opportune[dashboard]'")


def test_foxglove_sees_the_channels_and_their_messages(layers):
    robot, endpoint = layers.launch.robot, layers.launch.endpoint
    cmd = [sys.executable, "-m", "opportune.components.cli", "foxglove", "--deployment", "tests/fixtures/layers.toml",
           "--robot", robot, "--connect", endpoint, "--listen", "127.0.0.1:0"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    url: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line.rstrip())
            m = re.match(r"foxglove: (ws://\S+)", line)
            if m:
                url.append(m.group(1))
                ready.set()
        ready.set()

    threading.Thread(target=read, daemon=True).start()
    try:
        assert ready.wait(30) and url, "\n".join(lines)
        with websockets.connect(url[0], subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
            info = json.loads(ws.recv(timeout=10))
            assert info["op"] == "serverInfo"
            channels: dict[str, dict] = {}
            wanted = {"foxglove/log", "foxglove/scene", "foxglove/map", f"opportune/{robot}/data/state"}
            def advertised() -> bool:  # one message of the server's each time
                msg = ws.recv(timeout=10)
                if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                    for c in json.loads(msg)["channels"]:
                        channels[c["topic"]] = c
                return wanted <= set(channels)

            until("every channel advertised", advertised, 30, every_s=0, seen=lambda: sorted(channels))
            assert channels["foxglove/log"]["schemaName"] == "foxglove.Log"
            assert channels["foxglove/scene"]["schemaName"] == "foxglove.SceneUpdate"
            assert channels[f"opportune/{robot}/data/state"]["schemaName"] == "opportune.RobotState"
            assert channels["foxglove/log"]["encoding"] == "json"
            subs = {channels[t]["id"]: k + 1 for k, t in enumerate(sorted(wanted))}  # channel id -> subscription
            by_sub = {k + 1: t for k, t in enumerate(sorted(wanted))}

            def subscribe(*ids: int) -> None:
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": subs[c], "channelId": c} for c in ids]}))

            subscribe(*subs)  # all in one message, as Foxglove does
            refused: list[int] = []  # the channels the server refused a subscription to, at first
            reply = layers.submit(TaskRequest(type="GoTo", owner="Grace", latest_end_s=3000, params={"room": "Kitchen"}))
            assert isinstance(reply, Accepted)
            got: dict[str, list[dict]] = {t: [] for t in wanted}
            def done() -> bool:
                logs = " | ".join(m["message"] for m in got["foxglove/log"])
                robot_seen = any(e["id"] == f"robot/{robot}" for m in got["foxglove/scene"] for e in m["entities"])
                return (f"{reply.task_id} done" in logs and robot_seen and bool(got[f"opportune/{robot}/data/state"])
                        and bool(got["foxglove/map"]))  # fmt: skip

            def heard() -> bool:  # one message of the server's each time
                msg = ws.recv(timeout=10)
                if isinstance(msg, str) and (m := re.search(r"Unknown channel ID: (\d+)", json.loads(msg).get("message", ""))):
                    refused.append(int(m.group(1)))  # advertised but not yet in the server's table for us: again
                    assert len(refused) <= 20, "the server keeps refusing the subscription"
                    subscribe(int(m.group(1)))
                if isinstance(msg, bytes) and msg[0] == 1:  # message data: op, subscription, log time, payload
                    sub, _log_ns = struct.unpack_from("<IQ", msg, 1)
                    got[by_sub[sub]].append(json.loads(msg[13:]))
                return done()

            until("the task done, the robot, its state and the map", heard, 40, every_s=0,
                  seen=lambda: {t: len(v) for t, v in got.items()})  # fmt: skip
            print(f"subscriptions refused and sent again: {len(refused)}")
            log = got["foxglove/log"][0]
            assert set(log) >= {"timestamp", "level", "message", "name"} and set(log["timestamp"]) == {"sec", "nsec"}
            assert channels["foxglove/map"]["schemaName"] == "foxglove.SceneUpdate"
            places = [e for m in got["foxglove/map"] for e in m["entities"] if e["id"].startswith("place/")]
            assert {e["id"] for e in places} >= {"place/Home", "place/Kitchen"}  # the building, sent again for a late client
    finally:
        proc.terminate()
        code = proc.wait(timeout=20)
        print("\n".join(lines))
    assert code == 0
