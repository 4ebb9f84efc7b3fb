"""The dashboard's live socket under the test client, connected again and again: how often does the
snapshot never come?  (tests/unit/dashboard/test_web.py fails so, rarely, on a loaded machine.)

    PYTHONPATH=. .venv/bin/python bench/results/live-socket-flake/repro.py 300    # from the repository's root

Run it beside load (two ``yes > /dev/null`` on the 2-core machine) to see it.  For each connection
without a snapshot within 3 s it prints what the server had sent by then (the test client's send
queue, spied on), waits 30 s more, then prints every task of the app's event loop with the chain
of what it awaits (what found the cause: README.md), and stops."""

from __future__ import annotations

import asyncio
import queue
import sys
import threading
import time
from typing import Any

import litestar.testing.websocket_test_session as session
from litestar.testing import TestClient

import tests.unit.dashboard.test_web as web
from opportune.components.dashboard.web import Hub, make_app
from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog

building = find_map("office")
parts = (web.layout(building), web.form_of(find_catalog("default"), building))
sent: list[tuple[float, str]] = []
enter = session.WebSocketTestSession.__enter__


def spied(self: session.WebSocketTestSession) -> session.WebSocketTestSession:
    put = self.send_queue.put

    def spy(message: Any, *args: Any, **kwargs: Any) -> None:
        sent.append((time.monotonic(), message.get("type") if isinstance(message, dict) else repr(message)))
        put(message, *args, **kwargs)

    self.send_queue.put = spy  # type: ignore[method-assign]
    return enter(self)


session.WebSocketTestSession.__enter__ = spied  # type: ignore[method-assign]


def desk() -> web.Desk:
    board = web.Board("r7", [], web.Clock(epoch=1_700_000_000.0, speed=60.0, day_start_s=8 * 3600.0), parts[0])
    board.take_state("r7", web.RobotState(robot="r7", t_s=100, location="Home"))
    return web.Desk(board=board, building=parts[0], choices=parts[1])


def awaiting(task: asyncio.Task[Any]) -> list[str]:
    """What ``task`` awaits, outermost first (its stack shows the outermost frame only)."""
    chain, c = [], task.get_coro()
    while c is not None:
        frame = getattr(c, "cr_frame", None) or getattr(c, "ag_frame", None) or getattr(c, "gi_frame", None)
        where = f"{frame.f_code.co_filename.split('site-packages/')[-1]}:{frame.f_lineno}" if frame else ""
        chain.append(f"{getattr(c, '__qualname__', type(c).__name__)} {where}")
        c = getattr(c, "cr_await", None) or getattr(c, "ag_await", None) or getattr(c, "gi_yieldfrom", None)
    return chain


def dump(hub: Hub) -> None:
    """Every task of the app's loop, from inside the loop (it runs: the client spins on it)."""
    loop, done = hub.loop, threading.Event()
    assert loop is not None

    def inside() -> None:
        for task in asyncio.all_tasks(loop):
            print(f"task {task.get_name()}:\n    " + "\n    ".join(awaiting(task)), flush=True)
        done.set()

    loop.call_soon_threadsafe(inside)
    if not done.wait(5):
        print("the loop did not run the dump within 5 s", flush=True)


n, lost = int(sys.argv[1]), 0
for i in range(n):
    sent.clear()
    t0 = time.monotonic()
    hub = Hub()
    with TestClient(app=make_app(desk(), hub)) as client, client.websocket_connect("/api/live") as ws:
        try:
            ws.receive_text(timeout=3)
        except queue.Empty:
            lost += 1
            print(f"connection {i}: no snapshot in 3 s; sent: {[(round(t - t0, 2), k) for t, k in sent]}", flush=True)
            try:
                ws.receive_text(timeout=30)
                print(f"  it came at {time.monotonic() - t0:.1f} s", flush=True)
            except queue.Empty:
                print("  never (33 s)", flush=True)
            dump(hub)
            break
print(f"{lost} of {n} connections without a snapshot")
