"""The dashboard's HTTP side: the page, the HTTP API, the live WebSocket (Litestar).

Request and response types are the wire's own msgspec Structs (``TaskRequest``,
``UserReply``, ``Schedule``) and the board's, so the OpenAPI document
(``/api/schema/openapi.json``) and the wire cannot drift apart.  Every refusal
is the wire's ``Rejected {errors: [{code, detail, where}]}``: a body that does
not decode gets the same ``invalid_field`` with the same path as on Zenoh.

Nothing here knows Zenoh: the app talks to a :class:`Desk` (the layer's, or a
test's).  A Desk's asks never block: it is given a ``done`` callable that it
calls, from any thread, with the reply; the request awaits it on the event loop.
"""

from __future__ import annotations

import asyncio
import hmac
import re
from collections.abc import AsyncGenerator, Callable
from pathlib import Path
from typing import Any, Protocol

import msgspec
from litestar import Litestar, MediaType, Request, Response, delete, get, post
from litestar.connection import ASGIConnection, WebSocket
from litestar.exceptions import HTTPException, NotAuthorizedException, ValidationException
from litestar.handlers import BaseRouteHandler, send_websocket_stream, websocket
from litestar.openapi import OpenAPIConfig
from litestar.params import FromPath, FromQuery, JSONBody
from litestar.static_files import create_static_files_router

from opportune.components import __version__
from opportune.components.domain.layout import Layout
from opportune.components.runtime.timeofday import MissionDay, TimeError, read_deadline, read_window, say_time
from opportune.schemas import topics
from opportune.schemas.common import Error, ErrorCode
from opportune.schemas.names import NAME_WHOLE, NAME_WORDS
from opportune.schemas.requests import Rejected, UserReply
from opportune.schemas.schedule import Schedule
from opportune.schemas.task import TaskRequest

from .board import LEVEL_RANK, LogItem, RobotLive, TaskRow, View, logs_matching
from .form import Form

STATIC = Path(__file__).parent / "static"
COOKIE = "opportune_token"
QUEUE = 256  # updates a page may lag behind before it is dropped (it reconnects and gets a snapshot)

# the HTTP status of a refusal, by its first error's code; anything else is 422
STATUS = {
    "invalid_field": 400,
    "malformed_json": 400,
    "unknown_task": 404,
    "task_over": 409,
    "unauthorized": 401,
    "pool_full": 503,  # try later, or another robot
    "quota_full": 429,  # this owner's or client's tasks not done: try when one is done
    "reused_request_id": 422,  # the Idempotency-Key was used for another request
    "unavailable": 503,  # nothing serves srv/user: the deployment is not reached
    "no_answer": 503,
    "bad_reply": 502,
    "error_reply": 502,
}
# How long past the Desk's own ask timeout a request waits before it says no_answer
# itself (the Desk always answers within its timeout; this covers a layer stopping).
GRACE_S = 5.0

Answered = Callable[[UserReply], None]


class Desk(Protocol):
    """What the app needs from the dashboard: its board, and asks that block."""

    def view(self) -> View: ...

    def view_json(self) -> bytes: ...

    def layout(self) -> Layout | None: ...

    def form(self) -> Form | None: ...

    def now_s(self) -> int: ...

    def day(self) -> MissionDay | None:
        """The building's day (its zone, the moment mission time 0 stands for), when told."""

    @property
    def ask_timeout_s(self) -> float: ...

    def submit(self, request: TaskRequest, done: Answered, request_id: str | None = None) -> None:
        """Ask the user layer to take ``request`` (``request_id``: the Idempotency-Key);
        ``done(reply)`` once, from any thread."""

    def cancel(self, task_id: str, reason: str, done: Answered) -> None:
        """Ask the user layer to cancel ``task_id``; ``done(reply)`` once, from any thread."""


class Hub:
    """The pages connected live: each has a queue the layer's updates go to."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.pages: set[asyncio.Queue[str | None]] = set()
        self.sent = 0

    def join(self) -> asyncio.Queue[str | None]:
        q: asyncio.Queue[str | None] = asyncio.Queue(maxsize=QUEUE)
        self.pages.add(q)
        return q

    def leave(self, q: asyncio.Queue[str | None]) -> None:
        self.pages.discard(q)

    def publish(self, text: str) -> None:
        """From any thread: hand ``text`` to every page."""
        if self.loop is not None and self.pages:
            self.loop.call_soon_threadsafe(self._fanout, text)

    def _fanout(self, text: str) -> None:
        for q in list(self.pages):
            try:
                q.put_nowait(text)
                self.sent += 1
            except asyncio.QueueFull:  # a page that cannot keep up: end it, it reconnects
                self.pages.discard(q)
                q.get_nowait()
                q.put_nowait(None)


# An Idempotency-Key is the submit's request id on the wire: a Name
IDEMPOTENCY_KEY = re.compile(NAME_WHOLE)


def window_of(desk: Desk, by: str | None, window: str | None) -> tuple[int, int] | Error:
    """``?by=`` / ``?window=`` as (earliest start, latest end) in mission seconds, or why not."""
    where = "?by" if by is not None else "?window"
    if by is not None and window is not None:
        return Error(code="bad_window", detail="give ?by or ?window, not both", where="?by, ?window")
    now, day = desk.now_s(), desk.day()
    try:
        start, end = read_deadline(by, now, day) if by is not None else read_window(window or "", now, day)
    except TimeError as exc:
        hint = ""
        if " " in (by or window or "") and "+" not in (by or window or ""):  # a + the URL sent as is reads as a space
            hint = " (a + in a query string is sent as %2B: ?window=%2B0:%2B900)"
        return Error(code="bad_window", detail=f"{exc}{hint}", where=where)
    if window is not None and end <= start and start > 0:  # a start clamped to 0: a window over, below
        return Error(code="reversed_window", where=where,
                     detail=f"{window} ends ({say_time(end, day)}) before it starts ({say_time(start, day)})")  # fmt: skip
    if end <= now:
        return Error(code="window_over", where=where,
                     detail=f"{by or window} ends at {say_time(end, day)}, before now ({say_time(now, day)})")  # fmt: skip
    return start, end


def rejected(errors: list[Error]) -> Response[UserReply]:
    return Response(content=Rejected(errors=errors), status_code=STATUS.get(errors[0].code, 422))


async def asked(desk: Desk, start: Callable[[Answered], None]) -> UserReply:
    """What ``start(done)`` answers through ``done``, awaited here (the loop goes on meanwhile)."""
    loop = asyncio.get_running_loop()
    answer: asyncio.Future[UserReply] = loop.create_future()

    def settle(reply: UserReply) -> None:
        if not answer.done():
            answer.set_result(reply)

    def done(reply: UserReply) -> None:  # from any thread
        loop.call_soon_threadsafe(settle, reply)

    start(done)
    try:
        return await asyncio.wait_for(answer, desk.ask_timeout_s + GRACE_S)
    except TimeoutError:
        detail = f"the dashboard had no answer within {desk.ask_timeout_s + GRACE_S:.0f} s"
        return Rejected(errors=[Error(code="no_answer", detail=detail, where=topics.USER_SERVICE.pattern)])


def _reply(reply: UserReply, accepted_status: int) -> Response[UserReply]:
    if isinstance(reply, Rejected):
        return rejected(reply.errors)
    return Response(content=reply, status_code=accepted_status)


_UNKNOWN = "Object contains unknown field `"


def _validation(_: Request[Any, Any, Any], exc: ValidationException) -> Response[UserReply]:
    """Litestar decoded the body with msgspec, as the wire does: the same error, the same path."""
    extra = exc.extra if isinstance(exc.extra, list) else []
    errors = []
    for item in extra:
        if isinstance(item, dict):
            key = str(item.get("key", ""))
            message = str(item.get("message", exc.detail))
            source = getattr(item.get("source"), "value", item.get("source"))  # Litestar's ParamType, or "body"
            if source == "query":  # ?from_now=maybe: the query parameter, not a path in the body
                errors.append(Error(code="invalid_field", detail=message, where=f"?{key}"))
                continue
            key = "" if key == "data" else key.removeprefix("data.")  # the body itself is Litestar's "data"
            path = f"$.{key}" if key else "$"
            if message.startswith(_UNKNOWN):  # named in the path, as on the wire: $.prority
                path = f"{path}.{message.removeprefix(_UNKNOWN).rstrip('`')}"
            errors.append(Error(code="invalid_field", detail=message, where=path))
    if not errors:
        code: ErrorCode = "malformed_json" if "malformed" in str(exc.detail).lower() else "invalid_field"
        errors = [Error(code=code, detail=str(exc.detail), where="request body")]
    return rejected(errors)


def _http_error(request: Request[Any, Any, Any], exc: HTTPException) -> Response[UserReply]:
    where = request.url.path
    code: ErrorCode
    if exc.status_code == 401:
        code = "unauthorized"
    elif exc.status_code == 400 and request.method in ("POST", "PUT"):
        code, where = "malformed_json", "request body"  # a body that is not JSON at all
    else:
        code = "http_error"  # no such page, a method the path does not take: the status says which
    return Response(
        content=Rejected(errors=[Error(code=code, detail=str(exc.detail), where=where)]),
        status_code=exc.status_code,
    )


def make_app(desk: Desk, hub: Hub, token: str = "") -> Litestar:
    """The ASGI app: the page at ``/``, the API under ``/api``."""

    def guard(connection: ASGIConnection[Any, Any, Any, Any], _: BaseRouteHandler) -> None:
        if not token:
            return
        given = connection.headers.get("authorization", "").removeprefix("Bearer ").strip()
        # the page's own files and its socket carry the cookie the page got when opened with ?token=
        given = given or connection.query_params.get("token", "") or connection.cookies.get(COOKIE, "")
        if not hmac.compare_digest(given.encode(), token.encode()):
            raise NotAuthorizedException("give the dashboard's token: Authorization: Bearer TOKEN, or ?token=TOKEN")

    @get("/", include_in_schema=False)
    async def page(request: Request[Any, Any, Any]) -> Response[bytes]:
        """The page; opened with ?token= (the guard let it through), it keeps the token in a cookie."""
        response: Response[bytes] = Response(content=(STATIC / "index.html").read_bytes(), media_type=MediaType.HTML)
        if token:
            response.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        return response

    @get("/api/view", summary="Everything the page shows (what the live socket sends first)")
    async def view() -> View:
        return desk.view()

    @get("/api/robots", summary="Each robot: where it is, what it runs, what it holds, which peers are up")
    async def robots() -> list[RobotLive]:
        return [r.live for r in desk.view().robots]

    @get("/api/tasks", summary="Every task with its status")
    async def tasks() -> list[TaskRow]:
        return desk.view().tasks

    @get("/api/tasks/{task_id:str}", summary="One task")
    async def task(task_id: FromPath[str]) -> Response[TaskRow | UserReply]:
        for row in desk.view().tasks:
            if row.id == task_id:
                return Response(content=row)
        return rejected([Error(code="unknown_task", detail=f"no task {task_id!r} here", where=f"/api/tasks/{task_id}")])  # type: ignore[return-value]

    @post(
        "/api/tasks",
        summary="Submit a task (the wire's TaskRequest); ?from_now=true counts the window from the mission time "
        "now; ?by=TIME or ?window=WINDOW set the window as opportune submit reads them (10:30, tomorrow "
        "09:00, 2026-12-16T09:00, tomorrow 23:00-01:00, in the building's time zone); an Idempotency-Key "
        "header makes a retry safe (the same key gets the first answer, no second task)",
    )
    async def submit(
        request: Request[Any, Any, Any], data: JSONBody[TaskRequest], from_now: FromQuery[bool] = False,
        by: FromQuery[str | None] = None, window: FromQuery[str | None] = None,
    ) -> Response[UserReply]:  # fmt: skip
        key = request.headers.get("idempotency-key")
        if key is not None and not IDEMPOTENCY_KEY.fullmatch(key):
            return rejected([Error(code="invalid_field", where="Idempotency-Key header",
                                   detail=f"{key[:80]!r} is not a request id: {NAME_WORDS} "
                                   "(a UUID will do)")])  # fmt: skip
        if from_now:
            now = desk.now_s()
            data = msgspec.structs.replace(
                data, earliest_start_s=data.earliest_start_s + now, latest_end_s=data.latest_end_s + now
            )
        if by is not None or window is not None:
            read = window_of(desk, by, window)
            if isinstance(read, Error):
                return rejected([read])
            data = msgspec.structs.replace(data, earliest_start_s=read[0], latest_end_s=read[1])
        asking = data
        reply = await asked(desk, lambda done: desk.submit(asking, done, key))
        return _reply(reply, 201)

    @delete("/api/tasks/{task_id:str}", summary="Cancel a task", status_code=200)
    async def cancel(
        task_id: FromPath[str], reason: FromQuery[str] = "cancelled from the dashboard"
    ) -> Response[UserReply]:
        reply = await asked(desk, lambda done: desk.cancel(task_id, reason, done))
        return _reply(reply, 200)

    @get("/api/logs", summary="The peers' last log lines (data/log), oldest first; ?peer=task (or r1/task) and "
         "?level=WARNING keep one peer's, at that level or above")
    async def logs(peer: FromQuery[str] = "", level: FromQuery[str] = "DEBUG") -> Response[list[LogItem] | UserReply]:
        if level.upper() not in LEVEL_RANK:  # a typo would have shown every line, as if no level were asked
            return rejected([Error(code="invalid_field", where="?level",  # type: ignore[return-value]
                                   detail=f"{level[:40]!r} is not a log level: {', '.join(LEVEL_RANK)}")])  # fmt: skip
        return Response(content=logs_matching(desk.view().logs, peer, level))

    @get("/api/schedule", summary="Each robot's schedule: the chain still to run, the running subtask first")
    async def schedule() -> list[Schedule]:
        return [r.schedule for r in desk.view().robots if r.schedule is not None]

    @get("/api/map", summary="The building: its locations laid out, its paths")
    async def building() -> Layout | None:
        return desk.layout()

    @get("/api/catalog", summary="The submit form's choices: task types and their parameters, people, rooms, objects")
    async def catalog() -> Form | None:
        return desk.form()

    async def updates() -> AsyncGenerator[str, None]:
        # join first, then the snapshot: nothing said after it is lost, and an
        # update said before it and delivered after changes nothing (the page
        # replaces robots and rows, and numbers reschedules and feed items)
        q = hub.join()
        try:
            yield '{"kind":"snapshot","view":' + desk.view_json().decode() + "}"
            while True:
                text = await q.get()
                if text is None:
                    return
                yield text
        finally:
            hub.leave(q)

    @websocket("/api/live")
    async def live(socket: WebSocket[Any, Any, Any]) -> None:
        # Accepted here, before the stream and its listener for the page's
        # leaving start side by side: left to the stream, both would accept,
        # and when the connect event came late (a server still handing it
        # over) the one that lost the race waited in its accept for a message
        # the page never sends, and the snapshot was never sent.
        await socket.accept()
        await send_websocket_stream(socket, updates(), listen_for_disconnect=True)

    def started() -> None:
        hub.loop = asyncio.get_running_loop()

    api = [view, robots, tasks, task, submit, cancel, logs, schedule, building, catalog, live]
    return Litestar(
        route_handlers=[page, *api, create_static_files_router("/static", directories=[STATIC])],
        guards=[guard],
        on_startup=[started],
        exception_handlers={ValidationException: _validation, HTTPException: _http_error},
        openapi_config=OpenAPIConfig(
            title="Opportune dashboard",
            version=__version__,
            path="/api/schema",
            description="The HTTP side of `opportune dashboard` (docs/dashboard.md). Types are the wire's.",
        ),
        debug=False,
        logging_config=None,  # the peer's logging stays as runtime/peer.py set it
    )
