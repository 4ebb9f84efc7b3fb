"""A fleet's client on one host of a multi-host deployment, for test_fleet_hosts.

The test runs in the machine's own network namespace and cannot reach a
host's, so this program runs on the fleet's host (``ip netns exec``), connects
to the host's launcher on loopback and prints one JSON line per thing it
hears (the fleet's statuses and assignments), stamped with the wall time.  It
takes commands on stdin, one a line:

- ``submit ROOM START END PRIORITY`` a GoTo to ROOM, its window START..END
  mission seconds from now: prints the reply and the wall time it took;
- ``snapshot ROBOT``                 ROBOT's snapshot (the fleet's own for its name);

end of stdin stops it.

    python -m tests.integration.fleet_driver FLEET ENDPOINT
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
from opportune.schemas.pool import Snapshot
from opportune.schemas.task import TaskRequest


def main(fleet: str, endpoint: str) -> int:
    commands: queue.Queue[str] = queue.Queue()

    def read_commands() -> None:  # each line of stdin, then "" at its end
        for line in sys.stdin:
            commands.put(line)
        commands.put("")

    threading.Thread(target=read_commands, daemon=True).start()
    with Client(fleet, [endpoint], timeout_s=30.0) as client:
        assert client.session is not None
        heard = Collector(client.session, Keys(fleet), (topics.STATUS, topics.ASSIGNMENTS))
        client.wait_for("user")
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
            words = command.split()
            if words[0] == "submit":
                room, start, end, priority = words[1], int(words[2]), int(words[3]), int(words[4])
                snap = client.snapshot()
                now = snap.pool.t_s if isinstance(snap, Snapshot) else 0
                request = TaskRequest(type="GoTo", owner="Ann", earliest_start_s=now + start,
                                      latest_end_s=now + end, priority=priority, params={"room": room})  # fmt: skip
                asked = time.monotonic()
                reply = encode(client.submit(request)).decode()
                took = time.monotonic() - asked
                print(f'{{"kind": "reply", "wall": {time.time()!r}, "took_s": {took!r}, "room": "{room}", '
                      f'"payload": {reply}}}', flush=True)  # fmt: skip
            elif words[0] == "snapshot":
                with Client(words[1], [endpoint], timeout_s=30.0) as other:
                    snap_json = encode(other.snapshot()).decode()
                print(f'{{"kind": "snapshot", "robot": "{words[1]}", "wall": {time.time()!r}, '
                      f'"payload": {snap_json}}}', flush=True)  # fmt: skip
        heard.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
