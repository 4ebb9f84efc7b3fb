"""The dashboard against the built-in deployments, in a real browser.

``deploy/office.toml``, ``deploy/fleet.toml`` and ``deploy/office-secure.toml``
run as ``opportune up`` runs them (each on a free port, as the built-in files
say), from copies in which only the robot names differ (the test's own), each
with a data folder of its own (its recordings and journals go there).
``opportune dashboard --deployment COPY`` then finds them as a person's would,
by the state file ``up`` leaves.  Debian's Chromium,
driven by Playwright, uses the page as a person would: a task submitted
through the form is seen scheduled in the table and the Gantt chart, then
done; another is cancelled with its button.  The README's ``curl`` lines are
run as they are written, and a task submitted over HTTP and one submitted
over Zenoh land in the same pool.  Under the secure profile the dashboard is
a client with its own certificate (``dashboard``): it sees and asks what it
shows, and reads nothing else.

One deployment per kind, shared by the module's tests.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.launcher.client import Client
from opportune.components.runtime.session import open_session
from opportune.components.security.certs import make_credentials
from opportune.components.user.core import checked_task
from opportune.schemas import topics
from opportune.schemas.codec import decode, encode
from opportune.schemas.keys import Keys
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Accepted, AddTask, GetSnapshot
from opportune.schemas.task import Task, TaskRequest
from tests.conftest import ROOT, until
from tests.integration.programs import OPPORTUNE, Program

pytestmark = pytest.mark.slow  # every test here starts processes

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
# OPPORTUNE_SCREENSHOT=docs/dashboard.png keeps the picture the test takes
SHOT = os.environ.get("OPPORTUNE_SCREENSHOT", "")


def _browser_or_skip():  # noqa: ANN202
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("Playwright is not installed: pip install 'opportune[test]' (or pip install playwright)")
    if not Path(CHROMIUM).exists():
        pytest.skip("Chromium is not installed: apt-get install -y chromium")
    return sync_playwright


@dataclass
class Board:
    """``opportune dashboard`` running, its URL from its first line."""

    process: Program
    url: str

    def api(self, method: str, path: str, body: object = None) -> tuple[int, Any]:
        """The status and the JSON body, as ``json.loads`` reads it (the test checks its shape)."""
        data = json.dumps(body).encode() if body is not None else None
        request = urllib.request.Request(self.url.rstrip("/") + path, data=data, method=method)
        request.add_header("content-type", "application/json")
        try:
            with urllib.request.urlopen(request, timeout=30) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read())

    def until(self, what: str, condition: Callable[[], bool], timeout_s: float = 40.0) -> None:
        until(what, condition, timeout_s)


@dataclass
class Up:
    """A built-in deployment's copy under ``opportune up``, and the dashboard attached to it."""

    file: Path
    robot: str
    endpoint: str
    board: Board


def _copy(name: str, folder: Path, swaps: dict[str, str]) -> Path:
    """``deploy/<name>`` with only ``swaps`` made (exact texts, each present)."""
    text = (ROOT / "deploy" / name).read_text()
    for old, new in swaps.items():
        assert old in text, f"deploy/{name} no longer says {old!r}"
        text = text.replace(old, new)
    path = folder / name
    path.write_text(text)
    return path


def _up(file: Path, folder: Path, *up_args: str) -> Iterator[Up]:
    up = Program.opportune("up", str(file), *up_args, cwd=folder)
    board = None
    try:
        m = up.wait_for(r"up: robot (\S+) at (\S+), clock", 90)
        dash = Program.opportune("dashboard", "--deployment", str(file), "--http", "127.0.0.1:0", cwd=folder)
        board = Board(dash, dash.wait_for(r"dashboard: (http://\S+)", 60).group(1))
        yield Up(file=file, robot=m.group(1), endpoint=m.group(2), board=board)
    finally:
        codes = [board.process.stop(timeout_s=40)] if board is not None else []
        codes.append(up.stop(timeout_s=40))
        assert codes == [0] * len(codes), f"exit codes {codes} (dashboard, up)"


@pytest.fixture(scope="module")
def office(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Up]:
    folder = tmp_path_factory.mktemp("office")
    file = _copy("office.toml", folder, {'robot = "office"': 'robot = "dash-office"'})
    yield from _up(file, folder)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Up]:
    folder = tmp_path_factory.mktemp("fleet")
    swaps = {'robot = "fleet"': 'robot = "dash-fleet"', '"r1"': '"dash-r1"', '"r2"': '"dash-r2"', '"r3"': '"dash-r3"'}
    yield from _up(_copy("fleet.toml", folder, swaps), folder)


def _page(playwright, url: str):  # noqa: ANN001, ANN202
    browser = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGS)
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_selector("#conn:not(.off)", timeout=20_000)  # the live socket is open
    return browser, page, errors


def _submit_through_form(page, kind: str, owner: str, params: dict[str, str], end_min: int = 60) -> str:  # noqa: ANN001
    page.select_option("#f-type", kind)
    page.fill("#f-owner", owner)
    for name, value in params.items():
        page.select_option(f"#f-params [data-param={name}]", value)
    page.fill("#f-end", str(end_min))
    page.click("#f-send")
    page.wait_for_function("document.getElementById('submit-result').textContent.startsWith('accepted')", timeout=20_000)
    return page.inner_text("#submit-result").split()[1]


def _row_state(page, task_id: str, states: str, timeout_ms: int = 30_000) -> None:  # noqa: ANN001
    sel = " , ".join(f"#tasks tr[data-task='{task_id}'][data-state={s}]" for s in states.split())
    page.wait_for_selector(sel, timeout=timeout_ms)


@pytest.mark.browser
def test_the_office_page_submits_shows_and_cancels_tasks(office: Up, tmp_path: Path) -> None:
    sync_playwright = _browser_or_skip()
    with sync_playwright() as p:
        browser, page, errors = _page(p, office.board.url)
        try:
            assert office.robot in page.inner_text("#top")
            # the form is built from the catalog and the map
            types = page.eval_on_selector_all("#f-type option", "os => os.map(o => o.value)")
            assert {"GoTo", "DeliverDrink", "Escort"} <= set(types)
            assert page.locator("#map .place").count() == 20  # the office's locations
            assert page.locator("#map .robot[data-robot]").count() == 1
            # a task through the form: scheduled in the table and in the Gantt, then done
            first = _submit_through_form(page, "GoTo", "Grace", {"room": "Kitchen"})
            _row_state(page, first, "scheduled running done")
            page.wait_for_selector(f"#gantt rect.window[data-task='{first}']", timeout=10_000)
            page.wait_for_selector(f"#gantt rect.plan[data-task='{first}'], #gantt rect.running[data-task='{first}'], #gantt rect.done[data-task='{first}']", timeout=10_000)  # fmt: skip
            # a second one, with a window far ahead so it waits: cancelled with its button
            page.fill("#f-start", "300")
            second = _submit_through_form(page, "GoTo", "Heidi", {"room": "Lab"}, end_min=400)
            _row_state(page, second, "scheduled accepted")
            page.click(f"#tasks tr[data-task='{second}'] button.cancel")
            _row_state(page, second, "cancelled")
            _row_state(page, first, "done", timeout_ms=60_000)
            page.wait_for_selector(f"#gantt rect.done[data-task='{first}']", timeout=10_000)
            # the Gantt's reschedules are numbered and their causes listed below it
            assert page.locator("#causes li").count() >= 1
            assert "added" in page.inner_text("#causes")
            shot = Path(SHOT) if SHOT else tmp_path / "dashboard.png"
            page.screenshot(path=str(shot), full_page=True)
            assert shot.stat().st_size > 10_000
            assert errors == [], errors
        finally:
            browser.close()
    # the pool holds what the page said
    with Client(office.robot, [office.endpoint]) as client:
        snap = client.snapshot()
    assert isinstance(snap, Snapshot), snap
    states = {p.task.id: p.state for p in snap.pool.tasks}
    assert states[first] == "done" and states[second] == "cancelled"


@pytest.mark.browser
def test_with_a_token_the_page_opened_with_it_works_and_nothing_without_it(office: Up, tmp_path: Path) -> None:
    sync_playwright = _browser_or_skip()
    guarded = Program.opportune("dashboard", "--deployment", str(office.file), "--http", "127.0.0.1:0",
                                "--token", "s3cret", name="opportune dashboard --token", cwd=tmp_path)  # fmt: skip
    try:
        url = guarded.wait_for(r"dashboard: (http://\S+)", 60).group(1)
        board = Board(guarded, url)
        assert board.api("GET", "/api/tasks")[0] == 401
        with sync_playwright() as p:
            browser, page, errors = _page(p, url + "?token=s3cret")  # its files and socket carry the token
            try:
                assert page.locator("#map .place").count() == 20 and errors == [], errors
                refused = browser.new_page().goto(url)  # another person, without it
                assert refused is not None and refused.status == 401
            finally:
                browser.close()
    finally:
        assert guarded.stop(timeout_s=40) == 0


def _readme_curls() -> list[str]:
    """The README's curl lines, continuations joined."""
    text = (ROOT / "README.md").read_text().replace("\\\n", " ")
    return [line.strip() for line in text.splitlines() if line.strip().startswith("curl ")]


def _keep_into(payloads: list[bytes]) -> Callable[[zenoh.Sample], None]:
    """A subscriber's callback that keeps each payload heard."""
    return lambda sample: payloads.append(sample.payload.to_bytes())


def _curl(line: str, url: str, task_id: str = "") -> tuple[int, Any]:
    line = line.replace("http://127.0.0.1:8470/", url)
    if task_id:
        line = re.sub(r"/api/tasks/t\d+-\w+", f"/api/tasks/{task_id}", line)
    argv = [a for a in shlex.split(line.split("#", 1)[0]) if a != "-s"]
    r = subprocess.run([*argv, "-s", "-w", "\n%{http_code}"], capture_output=True, text=True, timeout=60)
    body, _, status = r.stdout.rpartition("\n")
    return int(status), json.loads(body)


def test_the_readmes_curl_lines_submit_list_and_cancel(office: Up) -> None:
    if shutil.which("curl") is None:
        pytest.skip("curl is not installed")
    submit, listing, cancel = _readme_curls()
    assert "-X POST" in submit and "-X DELETE" in cancel and "/api/tasks" in listing
    code, accepted = _curl(submit, office.board.url)
    assert code == 201 and accepted["type"] == "accepted", accepted
    task_id = accepted["task_id"]
    office.board.until("the task listed", lambda: any(r["id"] == task_id for r in _curl(listing, office.board.url)[1]))
    code, cancelled = _curl(cancel, office.board.url, task_id)
    assert code == 200 and cancelled == {"type": "accepted", "task_id": task_id}
    office.board.until("the cancel", lambda: office.board.api("GET", f"/api/tasks/{task_id}")[1]["state"] == "cancelled")


def test_the_http_api_and_zenoh_share_one_pool_and_one_way_of_refusing(office: Up) -> None:
    board = office.board
    code, openapi = board.api("GET", "/api/schema/openapi.json")
    assert code == 200 and {"/api/tasks", "/api/tasks/{task_id}", "/api/schedule", "/api/robots"} <= set(openapi["paths"])
    # over HTTP and over Zenoh: one pool, one numbering
    code, over_http = board.api("POST", "/api/tasks?from_now=true", {"type": "GoTo", "owner": "Ann", "latest_end_s": 3600, "params": {"room": "Lab"}})  # fmt: skip
    assert code == 201 and over_http["type"] == "accepted", over_http
    with Client(office.robot, [office.endpoint]) as client:
        view = board.api("GET", "/api/view")[1]
        now = view["robots"][0]["live"]["t_s"]
        request = TaskRequest(type="GoTo", owner="Bob", earliest_start_s=now, latest_end_s=now + 3600, params={"room": "Office201"})  # fmt: skip
        over_zenoh = client.submit(request)
        assert isinstance(over_zenoh, Accepted), over_zenoh
        snap = client.snapshot()
        assert isinstance(snap, Snapshot), snap
        pool = {p.task.id: p.task for p in snap.pool.tasks}
    assert {over_http["task_id"], over_zenoh.task_id} <= set(pool)
    assert pool[over_http["task_id"]].request.owner == "Ann"
    board.until("both listed", lambda: {over_zenoh.task_id, over_http["task_id"]} <= {r["id"] for r in board.api("GET", "/api/tasks")[1]})
    code, one = board.api("GET", f"/api/tasks/{over_http['task_id']}")
    assert code == 200 and one["owner"] == "Ann" and one["robot"] == office.robot
    # the same refusals as the wire: {code, detail, where}
    code, bad = board.api("POST", "/api/tasks", {"type": "GoTo", "owner": "Ann", "latest_end_s": -5})
    assert code == 400 and bad["errors"] == [{"code": "invalid_field", "detail": "Expected `int` >= 0", "where": "$.latest_end_s"}]  # fmt: skip
    code, unknown = board.api("POST", "/api/tasks?from_now=true", {"type": "Fly", "owner": "Ann", "latest_end_s": 60})
    assert code == 422 and unknown["errors"][0]["code"] == "unknown_task_type", unknown
    code, missing = board.api("DELETE", "/api/tasks/t99-Nothing")
    assert code == 404 and missing["errors"][0]["code"] == "unknown_task"
    # a task submitted over Zenoh is cancelled over HTTP
    code, cancelled = board.api("DELETE", f"/api/tasks/{over_zenoh.task_id}")
    assert code == 200 and cancelled["type"] == "accepted", cancelled
    board.until("the cancel", lambda: board.api("GET", f"/api/tasks/{over_zenoh.task_id}")[1]["state"] == "cancelled")
    code, schedule = board.api("GET", "/api/schedule")
    assert code == 200 and all(e["task_id"] != over_zenoh.task_id for s in schedule for e in s["entries"])
    code, robots = board.api("GET", "/api/robots")
    assert code == 200 and robots[0]["name"] == office.robot and "task" in robots[0]["peers"]


@pytest.mark.browser
def test_the_fleet_page_shows_three_robots_and_the_assignments(fleet: Up) -> None:
    sync_playwright = _browser_or_skip()
    with sync_playwright() as p:
        browser, page, errors = _page(p, fleet.board.url)
        try:
            page.wait_for_function("document.querySelectorAll('#map .robot[data-robot]').length === 3", timeout=20_000)
            assert "fleet" in page.inner_text("#top")
            task = _submit_through_form(page, "GoTo", "Ann", {"room": "Lab"})
            _row_state(page, task, "scheduled running done")
            robot = page.inner_text(f"#tasks tr[data-task='{task}'] td.robot-col")
            assert robot == "dash-r2", robot  # the second robot waits in the Lab: the cheapest
            page.wait_for_selector("#feed li[data-kind=assignment]", timeout=10_000)
            assert f"assign {task} to dash-r2" in page.inner_text("#feed")
            page.wait_for_selector("#gantt rect.window", timeout=10_000)
            assert errors == [], errors
        finally:
            browser.close()
    robots = {r["name"]: r for r in fleet.board.api("GET", "/api/robots")[1]}
    assert set(robots) == {"dash-r1", "dash-r2", "dash-r3"}
    assert all("task" in r["peers"] for r in robots.values())


# -- the secure profile: the dashboard is a client with its own certificate ----------
@pytest.fixture(scope="module")
def secure(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Up, Path]]:
    folder = tmp_path_factory.mktemp("secure")
    credentials = folder / "credentials"
    make_credentials(credentials)  # the default names: every peer, the launcher, the dashboard, a client
    file = _copy("office-secure.toml", folder, {'robot = "office"': 'robot = "dash-secure"'})
    for up in _up(file, folder, "--credentials", str(credentials)):
        yield up, credentials


def test_under_the_secure_profile_the_dashboard_sees_asks_and_reads_nothing_more(secure: tuple[Up, Path]) -> None:
    up, credentials = secure
    assert up.endpoint.startswith("tls/")
    board = up.board
    board.until("the robot's state", lambda: [r["location"] for r in board.api("GET", "/api/robots")[1]] == ["Home"])
    keys = Keys(up.robot)
    # what the dashboard may not read, it does not get: the commands to the robot, while the
    # launcher's own session (allowed to) sees them as the task goes on
    commands: dict[str, list[bytes]] = {"dashboard": [], "launcher": []}
    sessions = [open_session("secure-client", connect=[up.endpoint], credentials=str(credentials), identity=who)
                for who in commands]  # fmt: skip
    try:
        subs = [s.declare_subscriber(keys.of(topics.COMMAND), _keep_into(commands[who]))
                for s, who in zip(sessions, commands, strict=True)]  # fmt: skip
        code, accepted = board.api("POST", "/api/tasks?from_now=true", {"type": "GoTo", "owner": "Ann", "latest_end_s": 3600, "params": {"room": "Lab"}})  # fmt: skip
        assert code == 201 and accepted["type"] == "accepted", accepted
        task_id = accepted["task_id"]
        board.until("the task done", lambda: board.api("GET", f"/api/tasks/{task_id}")[1].get("state") == "done", 60)
        assert commands["launcher"], "the control: the launcher saw no command"
        assert commands["dashboard"] == []
        for sub in subs:
            sub.undeclare()
    finally:
        for s in sessions:
            s.close()
    view = board.api("GET", "/api/view")[1]
    (robot,) = view["robots"]
    assert robot["schedule"] is not None and any(e["task_id"] == task_id for e in robot["executed"])
    # a cancel through it is the user layer's answer: this one is over
    code, over = board.api("DELETE", f"/api/tasks/{task_id}")
    assert code == 409 and over["errors"][0]["code"] == "task_over", over


def test_the_dashboard_without_its_certificate_says_which_file_is_missing(secure: tuple[Up, Path], tmp_path: Path) -> None:
    up, credentials = secure
    partial = tmp_path / "credentials"
    partial.mkdir()
    shutil.copy(credentials / "ca.pem", partial / "ca.pem")  # the CA, but no dashboard.pem
    r = subprocess.run([*OPPORTUNE, "dashboard", "--deployment", str(up.file), "--credentials", str(partial),
                        "--http", "127.0.0.1:0"], capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 2, r.stdout + r.stderr
    assert "missing_credentials" in r.stderr and "dashboard" in r.stderr, r.stderr


def test_a_second_dashboard_on_the_first_ones_port_says_so_and_exits_1(office: Up) -> None:
    """A port taken is no bad input (exit 2, as it was): the address may be right and the port
    someone else's for now; exit 1, as ``opportune up`` and ``router`` say an endpoint taken."""
    address = office.board.url.removeprefix("http://").rstrip("/")
    r = subprocess.run([*OPPORTUNE, "dashboard", "--deployment", str(office.file), "--http", address],
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 1, r.stdout + r.stderr
    said = [line for line in r.stderr.splitlines() if "cannot listen" in line]
    assert len(said) == 1 and f"--http: cannot listen on {address}: Address already in use [http_port]" in said[0], r.stderr
    assert office.board.api("GET", "/api/tasks")[0] == 200  # the first one goes on


def test_under_the_secure_profile_observe_reads_the_pool_and_may_not_change_it(secure: tuple[Up, Path]) -> None:
    """The observer's identity may not ask srv/tasks (it also adds and cancels): the peers' rules
    answered its snapshot with silence, and it waited 10 s to say "nothing serves it: is the
    deployment running?". It asks srv/pool, which only reads, and gets the pool at once; an
    identity that may not ask that either (a plain client) does not wait for it."""
    up, credentials = secure
    base = [*OPPORTUNE, "observe", "--robot", up.robot, "--connect", up.endpoint, "--credentials", str(credentials),
            "--zenoh", "secure-client", "--once", "--wait", "2", "-v"]  # fmt: skip
    watched = subprocess.run(base, capture_output=True, text=True, timeout=60)
    assert watched.returncode == 0, watched.stdout + watched.stderr
    assert "nothing serves it" not in watched.stderr and "no snapshot" not in watched.stderr, watched.stderr
    assert "pool: none heard yet" not in watched.stdout, watched.stdout  # the snapshot's pool
    plain = subprocess.run([*base, "--identity", "client"], capture_output=True, text=True, timeout=60)
    assert "the client identity may not ask for the pool (srv/pool)" in plain.stderr, plain.stderr
    assert "nothing serves it" not in plain.stderr, plain.stderr


def test_under_the_secure_profile_the_dashboard_identity_cannot_add_a_task_past_the_user_layer(
    secure: tuple[Up, Path],
) -> None:
    """The dashboard asked srv/tasks for its snapshots, so its certificate could also add a task
    there, past the user layer's checks and quotas. It asks srv/pool now, and srv/tasks is not
    its: an add from it gets no answer, and the pool holds no such task."""
    up, credentials = secure
    made = checked_task(find_catalog("default"), find_map("office"),
                        TaskRequest(type="GoTo", owner="Mallory", latest_end_s=3600, params={"room": "Lab"}), "t99-GoTo", 0)  # fmt: skip
    assert isinstance(made, Task), made
    keys = Keys(up.robot)
    with open_session("secure-client", connect=[up.endpoint], credentials=str(credentials), identity="dashboard") as session:
        sneaked = list(session.get(keys.of(topics.TASK_SERVICE), payload=encode(AddTask(task=made)), timeout=3.0))
        assert sneaked == [], sneaked  # dropped by the peers' rules: no answer at all
        asked = list(session.get(keys.of(topics.POOL_SERVICE), payload=encode(GetSnapshot()), timeout=10.0))
        assert asked and asked[0].ok is not None, asked
        snap = decode(asked[0].ok.payload.to_bytes(), Snapshot)
        assert all(p.task.id != "t99-GoTo" for p in snap.pool.tasks)


def test_under_the_secure_profile_status_reads_the_pool_as_the_observer_and_says_why_not_as_a_client(
    secure: tuple[Up, Path],
) -> None:
    """`opportune status` as the observer reads the pool on srv/pool at once (the launcher's
    identity was needed); as a plain client, which may not read it, it says so at once (it waited
    10 s for an answer the peers' rules never give, then asked whether the deployment runs)."""
    up, credentials = secure
    base = [*OPPORTUNE, "status", "--robot", up.robot, "--connect", up.endpoint, "--credentials", str(credentials),
            "--zenoh", "secure-client"]  # fmt: skip
    seen = subprocess.run([*base, "--identity", "observer"], capture_output=True, text=True, timeout=60)
    assert seen.returncode == 0 and "pool:" in seen.stdout, seen.stdout + seen.stderr
    assert "which the observer identity may not ask" in seen.stderr, seen.stderr
    refused = subprocess.run([*base, "--identity", "client"], capture_output=True, text=True, timeout=60)
    assert refused.returncode == 4, refused.stdout + refused.stderr
    assert "the client identity may not read the pool: --identity observer may [unauthorized]" in refused.stderr, refused.stderr
