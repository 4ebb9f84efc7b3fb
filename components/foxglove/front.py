"""The live bridge's front door: both names of Foxglove's WebSocket protocol.

foxglove-sdk's server (0.30) accepts only the subprotocol ``foxglove.sdk.v1`` and
answers any other with HTTP 400; Lichtblick (the open-source Foxglove Studio many
ROS users run), earlier Foxglove versions and Foxglove's own client library
``@foxglove/ws-protocol`` offer ``foxglove.websocket.v1``.  The two are one
protocol under two names (the same messages, text and binary frames alike), so
the front listens where people connect, agrees to whichever of the two a client
offers, and relays every frame both ways, unchanged, over a connection of its
own to the SDK's server on a loopback port (``foxglove.sdk.v1``).  A client that
offers neither is refused in the handshake, as the SDK's server refuses it.

One asyncio loop on a thread of its own; each client costs two tasks.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from typing import Any

log = logging.getLogger("opportune.foxglove")

SDK = "foxglove.sdk.v1"
WEBSOCKET = "foxglove.websocket.v1"
SUBPROTOCOLS = (SDK, WEBSOCKET)


class Front:
    """Listens on ``host:port`` (0: a free one) and relays to the SDK's server on ``upstream``."""

    def __init__(self, host: str, port: int, upstream: int) -> None:
        self.host, self.requested, self.upstream = host, port, upstream
        self.port = 0
        self.clients = 0  # connected now
        self.served: dict[str, int] = {}  # subprotocol -> clients it served
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._stopped: asyncio.Future[None] | None = None
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="foxglove-front", daemon=True)

    def start(self) -> None:
        self._thread.start()
        self._ready.wait(10)
        if isinstance(self._failure, OSError):  # a port taken, an address not this machine's: one line, exit 1
            from opportune.components.errors import cannot_listen

            raise cannot_listen("--listen", self.host, self.requested, self._failure) from None
        if self._failure is not None:
            raise self._failure
        if not self.port:
            raise RuntimeError("the Foxglove front did not start listening within 10 s")

    def stop(self) -> None:
        if self._stopped is not None:
            self._loop.call_soon_threadsafe(lambda: self._stopped.done() or self._stopped.set_result(None))  # type: ignore[union-attr]
        self._thread.join(timeout=10)

    # -- its loop ----------------------------------------------------------------
    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._serve())
        except BaseException as exc:  # said by start(), on the caller's thread
            self._failure = exc
            self._ready.set()

    async def _serve(self) -> None:
        from websockets.asyncio.server import serve

        self._stopped = self._loop.create_future()
        async with serve(self._relay, self.host, self.requested, subprotocols=list(SUBPROTOCOLS),  # type: ignore[arg-type]
                         process_request=_offers_one, compression=None, max_size=None) as server:  # fmt: skip
            self.port = int(next(iter(server.sockets)).getsockname()[1])
            self._ready.set()
            await self._stopped

    async def _relay(self, client: Any) -> None:
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        agreed = str(client.subprotocol)
        self.served[agreed] = self.served.get(agreed, 0) + 1
        self.clients += 1
        try:
            async with connect(f"ws://127.0.0.1:{self.upstream}", subprotocols=[SDK],  # type: ignore[list-item]
                               compression=None, max_size=None, open_timeout=10) as server:  # fmt: skip
                pumps = [asyncio.ensure_future(_pump(client, server)), asyncio.ensure_future(_pump(server, client))]
                _, pending = await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
                for task in pending:
                    task.cancel()
                    with contextlib.suppress(asyncio.CancelledError, ConnectionClosed):
                        await task
        except (OSError, ConnectionClosed) as exc:
            log.info("a Foxglove client (%s) went: %s", agreed, exc)
        finally:
            self.clients -= 1


async def _pump(source: Any, sink: Any) -> None:
    """Every frame of ``source`` to ``sink``, as it came (text stays text, binary binary)."""
    from websockets.exceptions import ConnectionClosed

    with contextlib.suppress(ConnectionClosed):
        async for frame in source:
            await sink.send(frame)


def _offers_one(connection: Any, request: Any) -> Any:
    """Refuse, in the handshake, a client that offers neither name of the protocol."""
    offered = {p.strip() for v in request.headers.get_all("Sec-WebSocket-Protocol") for p in v.split(",")}
    if offered & set(SUBPROTOCOLS):
        return None
    from http import HTTPStatus

    return connection.respond(HTTPStatus.BAD_REQUEST, f"offer one of the subprotocols {', '.join(SUBPROTOCOLS)}\n")
