"""uvicorn on a thread of its own, beside the layer's main loop.

The layer's main thread handles what Zenoh delivers (runtime/peer.py); the
web side runs on an asyncio loop in this thread.  The socket is bound here,
before the thread starts, so a taken port fails ``opportune dashboard`` at
once with a clear error, and port 0 names the free port it got.
"""

from __future__ import annotations

import logging
import socket
import threading
import time

import uvicorn
from litestar import Litestar

from opportune.components.errors import ListenError, cannot_listen
from opportune.schemas.common import Error

log = logging.getLogger("opportune.dashboard")


class WebServer:
    def __init__(self, app: Litestar, host: str, port: int) -> None:
        try:
            self.socket = socket.create_server((host, port), family=socket.AF_INET6 if ":" in host else socket.AF_INET)
        except OSError as exc:
            raise cannot_listen("--http", host, port, exc) from None
        self.host = host
        self.port = int(self.socket.getsockname()[1])
        config = uvicorn.Config(app, log_level="warning", lifespan="on", ws="websockets-sansio", ws_ping_interval=20)
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self._run, name="http", daemon=True)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def _run(self) -> None:
        try:
            self.server.run(sockets=[self.socket])
        except Exception:  # the page is gone, the layer goes on: logged, not swallowed
            log.exception("the web server stopped")

    def start(self, timeout_s: float = 10.0) -> None:
        """Start serving; return once uvicorn says it has started."""
        self.thread.start()
        deadline = time.monotonic() + timeout_s
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise ListenError(Error(code="http_failed", detail="the web server did not start", where=self.url))
            time.sleep(0.02)

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=5)
        self.socket.close()
