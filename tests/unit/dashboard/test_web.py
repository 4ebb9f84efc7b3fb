"""The dashboard's web side alone: Litestar's test client against a Desk of the test's own.

No Zenoh here: the Desk holds a board fed with typed values, and answers asks
from a thread of its own, as the layer's main loop does.  What is checked is
what a browser or ``curl`` meets: the page and its files, every API path with
its replies and statuses, the wire's refusals ``{code, detail, where}``, the
token, and the live socket's snapshot and updates."""

from __future__ import annotations

import asyncio
import faulthandler
import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime
from zoneinfo import ZoneInfo

import msgspec
import pytest
from litestar.exceptions import WebSocketDisconnect  # noqa: E402
from litestar.testing import TestClient, WebSocketTestSession  # noqa: E402

from opportune.components.dashboard import web  # noqa: E402
from opportune.components.dashboard.board import Board, Clock, View  # noqa: E402
from opportune.components.dashboard.form import Form, form_of  # noqa: E402
from opportune.components.dashboard.web import Answered, Hub, make_app  # noqa: E402
from opportune.components.domain.building import find_map  # noqa: E402
from opportune.components.domain.catalog import find_catalog  # noqa: E402
from opportune.components.domain.layout import Layout, layout  # noqa: E402
from opportune.components.runtime.timeofday import MissionDay  # noqa: E402
from opportune.schemas.codec import encode  # noqa: E402
from opportune.schemas.common import Error, ErrorCode  # noqa: E402
from opportune.schemas.pool import PooledTask, TaskPool  # noqa: E402
from opportune.schemas.requests import Accepted, Rejected, UserReply  # noqa: E402
from opportune.schemas.schedule import Schedule, ScheduledSubtask  # noqa: E402
from opportune.schemas.state import RobotState  # noqa: E402
from opportune.schemas.task import Subtask, Task, TaskRequest  # noqa: E402

pytest.importorskip("litestar", reason="pip install 'opportune[dashboard]'")


GOTO = {"type": "GoTo", "owner": "Ann", "earliest_start_s": 0, "latest_end_s": 3600, "params": {"room": "Lab"}}


def _task(task_id: str, owner: str = "Ann") -> Task:
    request = TaskRequest(type="GoTo", owner=owner, latest_end_s=3600, params={"room": "Lab"})
    visit = Subtask(id=f"{task_id}.visit", task_id=task_id, type="Visit", owner=owner, start_location="Lab",
                    end_location="Lab", earliest_start_s=0, latest_end_s=3600, priority=5, operation_s=60)  # fmt: skip
    return Task(id=task_id, request=request, subtasks=[visit])


@dataclass
class Desk:
    """The layer's side, played by the test: a board, a clock, and asks answered from another thread."""

    board: Board
    building: Layout
    choices: Form
    now: int = 120
    timeout_s: float = 2.0
    answer: UserReply | None = field(default_factory=lambda: Accepted(task_id="t9-GoTo"))  # None: never answers
    asked: list[tuple[str, object]] = field(default_factory=list)
    request_ids: list[str | None] = field(default_factory=list)
    building_day: MissionDay | None = None

    def view(self) -> View:
        return self.board.view()

    def view_json(self) -> bytes:
        return encode(self.board.view())

    def layout(self) -> Layout | None:
        return self.building

    def form(self) -> Form | None:
        return self.choices

    def now_s(self) -> int:
        return self.now

    def day(self) -> MissionDay | None:
        return self.building_day

    @property
    def ask_timeout_s(self) -> float:
        return self.timeout_s

    def _later(self, done: Answered) -> None:
        if self.answer is not None:
            reply = self.answer
            threading.Timer(0.01, lambda: done(reply)).start()  # as the main loop would, later and elsewhere

    def submit(self, request: TaskRequest, done: Answered, request_id: str | None = None) -> None:
        self.asked.append(("submit", request))
        self.request_ids.append(request_id)
        self._later(done)

    def cancel(self, task_id: str, reason: str, done: Answered) -> None:
        self.asked.append(("cancel", (task_id, reason)))
        self._later(done)


@pytest.fixture(scope="module")
def office_parts() -> tuple[Layout, Form]:
    building = find_map("office")
    return layout(building), form_of(find_catalog("default"), building)


@pytest.fixture
def desk(office_parts: tuple[Layout, Form]) -> Desk:
    board = Board("r7", [], Clock(epoch=1_700_000_000.0, speed=60.0, day_start_s=8 * 3600.0), office_parts[0])
    board.take_state("r7", RobotState(robot="r7", t_s=100, location="Home"))
    board.take_pool("r7", TaskPool(robot="r7", t_s=100, tasks=[
        PooledTask(task=_task("t1-GoTo"), state="scheduled", expected_start_s=130, expected_end_s=400),
    ]))  # fmt: skip
    board.take_schedule("r7", Schedule(robot="r7", computed_at_s=100, entries=[
        ScheduledSubtask(subtask_id="t1-GoTo.visit", task_id="t1-GoTo", start_s=130, end_s=400,
                         start_location="Lab", end_location="Lab", priority=5),
    ]))  # fmt: skip
    return Desk(board=board, building=office_parts[0], choices=office_parts[1])


# Long enough for a loaded machine, short enough that a socket that never
# speaks fails this test instead of holding the whole suite (a receive without
# a timeout waits forever: it did once, in a suite run with two workers)
SOCKET_WAIT_S = 30.0


def _said(ws: WebSocketTestSession) -> str:
    """The live socket's next text, or the test fails saying it sent nothing."""
    try:
        return ws.receive_text(timeout=SOCKET_WAIT_S)
    except queue.Empty:
        # every thread's stack, the app's event loop among them, goes to the test's captured
        # stderr, to say where the snapshot was held (a lost snapshot had that cause once:
        # test_the_live_socket_sends_its_snapshot_when_the_connect_comes_late)
        faulthandler.dump_traceback(all_threads=True)
        pytest.fail(f"the live socket sent nothing in {SOCKET_WAIT_S:.0f} s; every thread's stack is in stderr")


def _client(desk: Desk, token: str = "") -> TestClient:
    return TestClient(app=make_app(desk, Hub(), token))


@pytest.fixture
def client(desk: Desk) -> Iterator[TestClient]:
    with _client(desk) as c:
        yield c


def test_the_page_and_its_files_are_served(client: TestClient) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert 'id="tasks"' in page.text and "dashboard.js" in page.text
    for name, kind in [("dashboard.js", "javascript"), ("dashboard.css", "text/css")]:
        assert f'"static/{name}"' in page.text
        r = client.get(f"/static/{name}")
        assert r.status_code == 200 and kind in r.headers["content-type"] and len(r.content) > 1000


def test_the_openapi_document_is_made_from_the_wire_types(client: TestClient) -> None:
    doc = client.get("/api/schema/openapi.json").json()
    assert {"/api/tasks", "/api/tasks/{task_id}", "/api/schedule", "/api/robots", "/api/map", "/api/catalog"} <= set(
        doc["paths"]
    )
    assert {"post", "get"} <= set(doc["paths"]["/api/tasks"]) and "delete" in doc["paths"]["/api/tasks/{task_id}"]
    request = doc["components"]["schemas"]["TaskRequest"]
    assert {"type", "owner", "latest_end_s"} <= set(request["required"])
    assert set(request["properties"]) == set(TaskRequest.__struct_fields__)


def test_reading_tasks_robots_the_schedule_the_map_and_the_catalog(client: TestClient) -> None:
    (row,) = client.get("/api/tasks").json()
    assert (row["id"], row["state"], row["expected_start_s"], row["robot"]) == ("t1-GoTo", "scheduled", 130, "r7")
    assert client.get("/api/tasks/t1-GoTo").json()["owner"] == "Ann"
    missing = client.get("/api/tasks/t2-Nothing")
    assert missing.status_code == 404
    assert missing.json()["errors"] == [
        {"code": "unknown_task", "detail": "no task 't2-Nothing' here", "where": "/api/tasks/t2-Nothing"}
    ]
    (robot,) = client.get("/api/robots").json()
    assert (robot["name"], robot["location"], robot["t_s"]) == ("r7", "Home", 100)
    (schedule,) = client.get("/api/schedule").json()
    assert [e["subtask_id"] for e in schedule["entries"]] == ["t1-GoTo.visit"]
    building = client.get("/api/map").json()
    assert len(building["places"]) == 20 and building["name"] == "office"
    form = client.get("/api/catalog").json()
    assert {"GoTo", "DeliverDrink"} <= {t["type"] for t in form["types"]} and "Alice" in form["people"]
    view = client.get("/api/view").json()
    assert view["top"] == "r7" and view["clock"]["day_start_s"] == 8 * 3600


def test_a_submit_is_handed_to_the_desk_and_its_answer_awaited(client: TestClient, desk: Desk) -> None:
    r = client.post("/api/tasks", json=GOTO)
    assert r.status_code == 201 and r.json() == {"type": "accepted", "task_id": "t9-GoTo"}
    kind, request = desk.asked[-1]
    assert kind == "submit" and request == msgspec.convert(GOTO, TaskRequest)
    # ?from_now=true: the window counts from the mission time now
    client.post("/api/tasks?from_now=true", json=GOTO)
    _, shifted = desk.asked[-1]
    assert isinstance(shifted, TaskRequest)
    assert (shifted.earliest_start_s, shifted.latest_end_s) == (desk.now, 3600 + desk.now)


def test_an_idempotency_key_is_the_submits_request_id_and_a_bad_one_reaches_no_one(client: TestClient, desk: Desk) -> None:
    key = "6f1c2b9e-7a43-4d0e-9a57-1b2c3d4e5f60"
    for _ in range(2):  # a retry sends the same key: the user layer answers it as the first (user/once.py)
        r = client.post("/api/tasks", json=GOTO, headers={"Idempotency-Key": key})
        assert r.status_code == 201
    client.post("/api/tasks", json=GOTO)
    assert desk.request_ids == [key, key, None]
    r = client.post("/api/tasks", json=GOTO, headers={"Idempotency-Key": "no spaces, please"})
    assert r.status_code == 400
    (error,) = r.json()["errors"]
    assert error["code"] == "invalid_field" and error["where"] == "Idempotency-Key header"
    assert len(desk.asked) == 3  # the refused one reached no one


def test_a_window_as_people_say_it_over_days_and_a_daylight_saving_night(client: TestClient, desk: Desk) -> None:
    madrid = ZoneInfo("Europe/Madrid")
    # mission time 0 is Sat 28 Mar 2026 09:00 in Madrid; now (mission 120 s) is 09:02; the clocks go forward tonight
    desk.building_day = MissionDay(origin=datetime(2026, 3, 28, 9, 0, tzinfo=madrid).timestamp(), timezone="Europe/Madrid")
    r = client.post("/api/tasks?by=tomorrow%2009:00", json={**GOTO, "latest_end_s": 0})
    assert r.status_code == 201
    _, request = desk.asked[-1]
    assert isinstance(request, TaskRequest) and (request.earliest_start_s, request.latest_end_s) == (120, 23 * 3600)
    client.post("/api/tasks", params={"window": "today 23:00-04:00"}, json=GOTO)
    _, request = desk.asked[-1]
    assert isinstance(request, TaskRequest) and (request.earliest_start_s, request.latest_end_s) == (14 * 3600, 18 * 3600)
    asked = len(desk.asked)
    for params, where, words in [({"by": "tomorrow 02:30"}, "?by", "does not exist"),
                                 ({"window": "soon"}, "?window", "is not a window"),
                                 ({"by": "2026-03-27T09:00"}, "?by", "before now")]:  # fmt: skip
        r = client.post("/api/tasks", params=params, json=GOTO)
        assert r.status_code in (400, 422)
        (error,) = r.json()["errors"]
        assert error["where"] == where and words in error["detail"], error
    assert len(desk.asked) == asked  # refused here: nothing reached the user layer
    desk.building_day = None
    r = client.post("/api/tasks?by=10:30", json=GOTO)
    assert "time of day is not known" in r.json()["errors"][0]["detail"]


def test_a_body_that_does_not_decode_gets_the_wires_refusal_and_reaches_no_one(client: TestClient, desk: Desk) -> None:
    cases = [
        ({**GOTO, "latest_end_s": -5}, {"code": "invalid_field", "detail": "Expected `int` >= 0", "where": "$.latest_end_s"}),
        ({**GOTO, "prority": 3}, {"code": "invalid_field", "detail": "Object contains unknown field `prority`", "where": "$.prority"}),
        ({"type": "GoTo", "owner": "Ann"}, {"code": "invalid_field", "detail": "Object missing required field `latest_end_s`", "where": "$"}),
    ]  # fmt: skip
    for body, error in cases:
        r = client.post("/api/tasks", json=body)
        assert r.status_code == 400, r.text
        assert r.json() == {"type": "rejected", "errors": [error]}, body
    bad = client.post("/api/tasks", content=b"{not json", headers={"content-type": "application/json"})
    assert bad.status_code == 400 and bad.json()["errors"][0]["code"] == "malformed_json", bad.text
    # a query parameter that does not read is named as the query parameter, not as a path in the body
    r = client.post("/api/tasks?from_now=maybe", json=GOTO)
    assert r.status_code == 400 and [e["where"] for e in r.json()["errors"]] == ["?from_now"], r.text
    assert desk.asked == []


def test_a_window_that_cannot_be_is_refused_before_it_reaches_anyone(client: TestClient, desk: Desk) -> None:
    """A reversed ?window= is refused at ?window, its ends said; a + sent unencoded (read as a
    space) is refused with the hint to send it as %2B."""
    r = client.post("/api/tasks", params={"window": "+1800:+900"}, json=GOTO)
    assert r.status_code == 422
    (error,) = r.json()["errors"]
    assert (error["code"], error["where"]) == ("reversed_window", "?window") and "before it starts" in error["detail"]
    r = client.post("/api/tasks?window=+0:+900", json=GOTO)  # what curl sends of an unencoded +
    (error,) = r.json()["errors"]
    assert (error["code"], error["where"]) == ("bad_window", "?window") and "%2B" in error["detail"], error
    assert desk.asked == []


def test_a_refusal_keeps_its_errors_and_gets_the_status_its_code_says(client: TestClient, desk: Desk) -> None:
    refusals: list[tuple[ErrorCode, int]] = [("unknown_task_type", 422), ("unavailable", 503), ("pool_full", 503), ("task_over", 409)]
    for code, status in refusals:
        desk.answer = Rejected(errors=[Error(code=code, detail="because", where="$.type")])
        r = client.post("/api/tasks", json=GOTO)
        assert r.status_code == status, code
        assert r.json()["errors"] == [{"code": code, "detail": "because", "where": "$.type"}]


def test_a_desk_that_never_answers_gets_no_answer_not_a_hung_request(
    client: TestClient, desk: Desk, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(web, "GRACE_S", 0.1)
    desk.answer, desk.timeout_s = None, 0.1
    r = client.post("/api/tasks", json=GOTO)
    assert r.status_code == 503 and r.json()["errors"][0]["code"] == "no_answer"


def test_a_cancel_is_handed_to_the_desk_with_its_reason(client: TestClient, desk: Desk) -> None:
    desk.answer = Accepted(task_id="t1-GoTo")
    r = client.delete("/api/tasks/t1-GoTo?reason=not%20needed")
    assert r.status_code == 200 and r.json() == {"type": "accepted", "task_id": "t1-GoTo"}
    assert desk.asked[-1] == ("cancel", ("t1-GoTo", "not needed"))
    client.delete("/api/tasks/t1-GoTo")
    assert desk.asked[-1] == ("cancel", ("t1-GoTo", "cancelled from the dashboard"))


def test_an_unknown_path_or_method_is_refused_in_the_wires_shape(client: TestClient) -> None:
    r = client.get("/api/nothing")
    assert r.status_code == 404 and r.json()["errors"][0]["code"] == "http_error"
    r = client.put("/api/tasks", json=GOTO)
    assert r.status_code == 405 and r.json()["errors"][0]["code"] == "http_error"


def test_with_a_token_every_request_must_carry_it(desk: Desk) -> None:
    with _client(desk, token="s3cret") as c:
        for path in ["/", "/api/tasks", "/api/schema/openapi.json"]:
            r = c.get(path)
            assert r.status_code == 401, path
            assert r.json()["errors"][0]["code"] == "unauthorized"
        assert c.get("/api/tasks", headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert c.get("/api/tasks", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        assert c.get("/api/tasks?token=s3cret").status_code == 200
        assert c.post("/api/tasks", json=GOTO).status_code == 401 and desk.asked == []
        with pytest.raises(WebSocketDisconnect, match="token"), c.websocket_connect("/api/live") as ws:
            _said(ws)  # refused at the handshake
        with c.websocket_connect("/api/live?token=s3cret") as ws:
            assert msgspec.json.decode(_said(ws))["kind"] == "snapshot"
    # a browser opens /?token=...: the page keeps it in a cookie its files and socket then carry
    with _client(desk, token="s3cret") as browser:
        assert browser.get("/static/dashboard.js").status_code == 401
        opened = browser.get("/?token=s3cret")
        assert opened.status_code == 200 and "opportune_token" in opened.headers["set-cookie"]
        assert "httponly" in opened.headers["set-cookie"].lower()
        assert browser.get("/static/dashboard.js").status_code == 200
        with browser.websocket_connect("/api/live") as ws:
            assert msgspec.json.decode(_said(ws))["kind"] == "snapshot"


def test_the_live_socket_sends_the_snapshot_then_each_update(desk: Desk) -> None:
    hub = Hub()
    with TestClient(app=make_app(desk, hub)) as c, c.websocket_connect("/api/live") as ws:
        first = msgspec.json.decode(_said(ws))
        assert first["kind"] == "snapshot"
        assert [r["id"] for r in first["view"]["tasks"]] == ["t1-GoTo"]
        desk.board.update()  # what the snapshot holds is said
        desk.board.take_state("r7", RobotState(robot="r7", t_s=140, location="Lab"))
        update = desk.board.update()
        assert update is not None
        text = '{"kind":"update","update":' + encode(update).decode() + "}"
        threading.Thread(target=hub.publish, args=(text,)).start()  # from another thread, as the layer's tick
        got = msgspec.json.decode(_said(ws))
        assert got["kind"] == "update" and got["update"]["live"][0]["location"] == "Lab"
        assert hub.sent == 1


def test_the_live_socket_sends_its_snapshot_when_the_connect_comes_late(desk: Desk) -> None:
    """A server may hand the app its connect event after the app began to wait for it, and may
    give a message to whichever of two waiting receives it likes.  The socket's accept must come
    before its stream and its listener for the page's leaving start side by side: left to them,
    both accepted, the one that lost the connect waited in its accept for a message no page
    sends, and the snapshot never came (seen, rarely, under the test client on a loaded
    machine).  Raw ASGI, the connect held back, each message to the receive that asked last."""
    scope = {"type": "websocket", "asgi": {"version": "3.0"}, "scheme": "ws", "http_version": "1.1",
             "path": "/api/live", "raw_path": b"/api/live", "root_path": "", "query_string": b"",
             "headers": [(b"host", b"testserver")], "client": ("127.0.0.1", 50000),
             "server": ("testserver", 80), "subprotocols": []}  # fmt: skip

    async def run() -> tuple[list[str], int]:
        waiting: list[asyncio.Future[dict[str, object]]] = []
        most = 0  # receives waiting at once
        sent: list[str] = []

        async def receive() -> dict[str, object]:
            nonlocal most
            waiting.append(asyncio.get_running_loop().create_future())
            most = max(most, len(waiting))
            return await waiting[-1]

        async def send(message: dict[str, object]) -> None:
            sent.append(str(message.get("text") or message["type"]))

        async def deliver(message: dict[str, object]) -> None:
            for _ in range(500):
                if waiting:
                    waiting.pop().set_result(message)
                    return
                await asyncio.sleep(0.001)
            raise AssertionError(f"nobody received {message}")

        call = asyncio.ensure_future(make_app(desk, Hub())(scope, receive, send))  # type: ignore[arg-type]
        for _ in range(50):  # the app starts, and waits for its connect
            await asyncio.sleep(0)
        await deliver({"type": "websocket.connect"})
        for _ in range(500):  # 5 s
            if any(text.startswith('{"kind":"snapshot"') for text in sent):
                break
            await asyncio.sleep(0.01)
        await deliver({"type": "websocket.disconnect", "code": 1000})
        await asyncio.wait_for(call, 5)
        return sent, most

    sent, most = asyncio.run(run())
    assert sent[0] == "websocket.accept"
    assert len(sent) > 1 and msgspec.json.decode(sent[1])["kind"] == "snapshot", sent
    assert most == 1, f"{most} receives waited at once"


def test_the_peers_log_lines_are_read_by_peer_and_level(client: TestClient, desk: Desk) -> None:
    from opportune.schemas.logs import LogLevel, LogLine

    board = desk.board
    lines: list[tuple[str, LogLevel, str]] = [("task", "INFO", "accepted t1-GoTo"), ("subtask", "WARNING", "path blocked"),
                              ("task", "ERROR", "the scheduler is gone"), ("user", "DEBUG", "tick")]  # fmt: skip
    for peer, level, text in lines:
        board.take_log("r7", LogLine(peer=peer, level=level, message=text, t_s=200))
    every = client.get("/api/logs").json()
    assert [(i["n"], i["peer"], i["level"]) for i in every] == [
        (1, "task", "INFO"), (2, "subtask", "WARNING"), (3, "task", "ERROR"), (4, "user", "DEBUG")]
    assert [i["message"] for i in client.get("/api/logs?peer=task").json()] == ["accepted t1-GoTo", "the scheduler is gone"]
    assert [i["peer"] for i in client.get("/api/logs?level=warning").json()] == ["subtask", "task"]
    assert [i["n"] for i in client.get("/api/logs?peer=r7/task&level=ERROR").json()] == [3]
    r = client.get("/api/logs?level=LOUD")  # not every line, as if no level were asked: refused, naming it
    assert r.status_code == 400 and r.json()["errors"][0]["where"] == "?level" and "WARNING" in r.text, r.text
    assert [i["n"] for i in client.get("/api/view").json()["logs"]] == [1, 2, 3, 4]  # what the page gets too
