"""A watcher on one host of a multi-host deployment, for test_multihost.

The test runs in the machine's own network namespace and cannot open a
session on a host's, so this program runs on the host (``ip netns exec``):
it connects to the host's launcher on loopback, and prints one JSON line per
sample of the topics the test checks (statuses, decisions, events, robot
states, subtask commands; ``kind`` the topic's name), stamped with the wall
time it arrived.  A line
``snapshot`` on its stdin asks the task layer for its snapshot, printed the
same way; end of stdin stops it.

    python -m tests.integration.observe ROBOT ENDPOINT
"""

from __future__ import annotations

import json
import queue
import sys
import threading
import time

from opportune.components.launcher.client import Client
from opportune.components.runtime.collect import Collector
from opportune.schemas import topics
from opportune.schemas.codec import encode
from opportune.schemas.keys import Keys

WATCHED = (topics.STATUS, topics.DECISIONS, topics.EVENTS, topics.STATE, topics.COMMAND)


def main(robot: str, endpoint: str) -> int:
    commands: queue.Queue[str] = queue.Queue()

    def read_commands() -> None:  # each line of stdin, then "" at its end
        for line in sys.stdin:
            commands.put(line)
        commands.put("")

    threading.Thread(target=read_commands, daemon=True).start()
    with Client(robot, [endpoint], timeout_s=10.0) as client:
        assert client.session is not None
        with Collector(client.session, Keys(robot), WATCHED) as heard:
            print(json.dumps({"kind": "ready", "wall": time.time()}), flush=True)
            while True:
                for h in heard.take():  # one line each, the topic's name as its kind
                    print(f'{{"kind": "{h.topic.name}", "wall": {h.wall!r}, "payload": {h.payload.decode()}}}', flush=True)
                try:
                    command = commands.get(timeout=0.05)
                except queue.Empty:
                    continue
                if not command:
                    break
                if command.strip() == "snapshot":
                    snap = encode(client.snapshot()).decode()
                    print(f'{{"kind": "snapshot", "wall": {time.time()!r}, "payload": {snap}}}', flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
