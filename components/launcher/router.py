"""``opportune router``: the Zenoh router that the hosts of a deployment meet at.

There is no ``zenohd`` on PyPI or in Debian (docs/zenoh.md), and a zenoh-python
session in ``mode: "router"`` routes like one, so this command is that
session, from ``deploy/zenoh/router.json5`` (or another profile), listening
where ``--listen`` says.  It prints one line per peer token that comes or
goes under ``opportune/*/alive/*``, with the wall time: that is the log of
which host is reachable, and what the multi-host test reads to measure how
soon a host is back after its link is restored.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable

import zenoh

from opportune.components.exits import EXIT_FAILED
from opportune.components.runtime.session import open_session, zenoh_config, zenoh_reason
from opportune.schemas import topics
from opportune.schemas.keys import every_robot

ALIVE = every_robot(topics.ALIVE)


def run_router(
    profile: str,
    listen: list[str],
    stop: threading.Event,
    out: Callable[[str], None] = print,
) -> int:
    """Route until ``stop`` is set; 0 on a clean stop, 1 if it cannot listen (a port taken, an
    address not this machine's), as ``opportune up`` on a port taken (components/exits.py)."""
    try:
        session = open_session(profile, listen=listen)
    except zenoh.ZError as exc:
        named = ", ".join(listen) or f"the endpoints of profile {profile!r}"
        print(f"error: the router cannot listen on {named}: {zenoh_reason(exc)}", file=sys.stderr)
        return EXIT_FAILED
    with session:
        where = listen or _endpoints(profile)
        out(f"router {session.zid()} listening on {', '.join(where)}; Ctrl-C stops it")
        tokens = session.liveliness().declare_subscriber(ALIVE, history=True)  # a channel, read below
        while not stop.is_set():
            sample = tokens.try_recv()
            if sample is None:
                stop.wait(0.05)
                continue
            what = "up" if sample.kind == zenoh.SampleKind.PUT else "down"
            out(f"{time.time():.3f} {sample.key_expr} {what}")
        tokens.undeclare()
    out("router stopped")
    return 0


def _endpoints(profile: str) -> list[str]:
    import json

    value = json.loads(zenoh_config(profile).get_json("listen/endpoints") or "[]")
    return list(value) if isinstance(value, list) else [str(value)]
