"""What people read (issue 26), as a person meets it: ``opportune up`` of the office with a
world playing six requests (``tests/fixtures/people_read.toml``: the elevator breaks, Grace's
trip to the Lab runs past its expected end, and the timeout's repair cancels it, the lowest
priority), two more requests from the command line, each missing a parameter, and
``opportune dashboard`` attached.  Then, in Debian's Chromium through Playwright and over
``GET /api/tasks``:

- each task says its own reason: the trip its cancellation; the others nothing of it, at
  most that the repair moved them; a task done before the repair, nothing;
- the two refused requests are there whole: type, owner, window and parameters as asked,
  each fault's code and place;
- the peers' log lines beside the events, filtered by peer and by level;
- the same page at a phone's width: the task table does not scroll sideways, the map and the
  Gantt chart keep their text at a readable size;

and the recording holds the peers' log lines as ``foxglove.Log``.
"""

from __future__ import annotations

import json
import re
import shutil
import urllib.request
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import ROOT, until
from tests.integration.programs import Program, up

pytestmark = [pytest.mark.slow, pytest.mark.browser]

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip
FIXTURES = ROOT / "tests" / "fixtures"
OWNERS = {"Dave": "DeliverMessage", "Grace": "GoTo", "Carol": "DeliverMessage", "Erin": "GoTo", "Frank": "GoTo",
          "Heidi": "GoTo"}  # fmt: skip
PHONE = {"width": 390, "height": 844}  # a phone held upright, in CSS pixels


def _playwright_or_skip() -> Any:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("Playwright is not installed: pip install 'opportune[test]'")
    if not Path(CHROMIUM).exists():
        pytest.skip("Chromium is not installed: apt-get install -y chromium")
    return sync_playwright


def _get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=30) as r:
        return json.loads(r.read())


def test_each_task_says_its_own_reason_and_a_refused_request_is_kept_whole(tmp_path: Path) -> None:
    sync_playwright = _playwright_or_skip()
    for name in ("people_read.toml", "people_read_scenario.toml"):
        shutil.copy(FIXTURES / name, tmp_path / name)
    env = {"OPPORTUNE_RUNTIME_DIR": str(tmp_path / "run")}
    robot = "it-people-read"
    deployment = up(tmp_path / "people_read.toml", robot, cwd=tmp_path, env=env)
    dashboard: Program | None = None
    try:
        deployment.wait_for(rf"up: robot {robot} at ")
        where = ["--deployment", str(tmp_path / "people_read.toml")]
        dashboard = Program.opportune("dashboard", *where, "--http", "127.0.0.1:0", cwd=tmp_path, env=env,
                                      name="opportune dashboard")  # fmt: skip
        url = dashboard.wait_for(r"dashboard: (http://\S+)", 60).group(1).rstrip("/")
        # two requests from the command line, each missing a parameter: refused, exit 4
        transport = Program.opportune("submit", "Transport", "--owner", "Ivan", "--param", "object=Parcel",
                                      "--param", "to=Lab", "--window", "+10m:+50m", "--priority", "4", *where,
                                      cwd=tmp_path, env=env, name="submit Transport")  # fmt: skip
        message = Program.opportune("submit", "DeliverMessage", "--owner", "Judy", "--window", "+0:+30m", *where,
                                    cwd=tmp_path, env=env, name="submit DeliverMessage")  # fmt: skip
        assert transport.process.wait(timeout=60) == 4 and message.process.wait(timeout=60) == 4

        def rows() -> dict[str, dict[str, Any]]:
            return {r["owner"]: r for r in _get(url + "/api/tasks")}

        def over() -> bool:
            seen = rows()
            return all(o in seen and seen[o]["state"] in ("done", "cancelled") for o in OWNERS)

        until("every task of the world done or cancelled", over, 240, every_s=0.5, failed=deployment.exited,
              seen=lambda: {o: r["state"] for o, r in rows().items()})  # fmt: skip
        api = rows()

        # each task's own reason
        trip = api["Grace"]
        assert trip["state"] == "cancelled" and trip["reason"].endswith("is cancelled: lowest priority (1)"), trip
        for owner in ("Dave", "Carol", "Erin", "Frank", "Heidi"):
            row = api[owner]
            assert row["state"] == "done", row
            assert row["reason"] == "" or row["reason"].startswith("moved by the repair of: "), row
            assert not re.search(r"cancel|no plan|lowest priority", row["reason"]), row
        assert api["Dave"]["reason"] == ""  # done before the repair: nothing of it
        assert any(api[o]["reason"].startswith("moved by the repair of: ") for o in ("Carol", "Erin", "Frank", "Heidi"))

        # the refused requests, whole
        refused = {r["type"]: r for r in api.values() if r["state"] == "rejected"}
        assert set(refused) == {"Transport", "DeliverMessage"}, api
        carry, tell = refused["Transport"], refused["DeliverMessage"]
        assert (carry["owner"], carry["priority"], carry["params"]) == ("Ivan", 4, {"object": "Parcel", "to": "Lab"})
        assert carry["latest_end_s"] - carry["earliest_start_s"] == 40 * 60 and carry["earliest_start_s"] > 0
        assert [(e["code"], e["where"]) for e in carry["errors"]] == [("missing_parameter", "request.params")]
        assert "'from'" in carry["errors"][0]["detail"]
        assert (tell["owner"], tell["params"], tell["latest_end_s"] - tell["earliest_start_s"]) == ("Judy", {}, 1800)
        assert [(e["code"], e["where"]) for e in tell["errors"]] == [("missing_parameter", "request.params")]
        assert carry["at"]["latest_end"] and tell["at"]["earliest_start"]  # and said as times of day
        # `opportune status` lists them too, after the pool
        status = Program.opportune("status", *where, cwd=tmp_path, env=env, name="status")
        assert status.process.wait(timeout=60) == 0
        status.wait_for(r"rejected: 2 requests")
        status.wait_for(r"t\d+-Transport\s+rejected\s+Transport for Ivan, window \d\d:\d\d-\d\d:\d\d .*object=Parcel, to=Lab")

        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            try:
                _the_page(browser, url, api)
                _the_page_on_a_phone(browser, url)
            finally:
                browser.close()
    finally:
        codes = [dashboard.stop()] if dashboard is not None else []
        codes.append(deployment.stop())
    assert codes == [0] * len(codes), codes
    _the_recording_holds_the_peers_lines(tmp_path, robot)


def _open(browser: Any, url: str, viewport: dict[str, int]) -> Any:
    page = browser.new_page(viewport=viewport)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_selector("#conn:not(.off)", timeout=20_000)  # the live socket is open
    page.wait_for_function("document.querySelectorAll('#tasks tbody tr').length >= 8", timeout=20_000)
    page.errors = errors
    return page


def _the_page(browser: Any, url: str, api: dict[str, dict[str, Any]]) -> None:
    page = _open(browser, url, {"width": 1400, "height": 1000})
    cells = page.eval_on_selector_all(
        "#tasks tbody tr",
        """rows => rows.map(tr => Object.fromEntries([...tr.cells].filter(td => td.dataset.col)
             .map(td => [td.dataset.col, td.innerText.trim()])))""",
    )
    shown = {c["owner"]: c for c in cells}
    for owner, row in api.items():  # each reason on the page as the API says it
        if row["state"] != "rejected":
            assert shown[owner]["reason"] == row["reason"], (owner, shown[owner], row)
    carry = shown["Ivan"]
    assert carry["type"].startswith("Transport") and "object=Parcel, to=Lab" in carry["type"], carry
    assert re.fullmatch(r"\d\d:\d\d–\d\d:\d\d", carry["window"]) and carry["priority"] == "4", carry
    assert carry["state"] == "rejected" and "missing_parameter" in carry["reason"] and "'from'" in carry["reason"]
    judy = page.locator("tr[data-state=rejected]", has_text="Judy")
    assert judy.locator(".fault[data-code=missing_parameter]").count() == 1
    assert judy.locator("td[data-col=type] .params").inner_text() == "no parameters"
    # the peers' log lines beside the events, filtered by peer and by level
    page.wait_for_selector("#logs li", timeout=20_000)
    peers = page.eval_on_selector_all("#log-peer option", "o => o.map(x => x.value).filter(Boolean)")
    assert {"task", "user", "subtask"} <= set(peers), peers
    page.select_option("#log-peer", "task")
    assert set(page.eval_on_selector_all("#logs li", "l => l.map(x => x.dataset.peer)")) == {"task"}
    page.select_option("#log-peer", "")
    page.select_option("#log-level", "WARNING")
    levels = set(page.eval_on_selector_all("#logs li", "l => l.map(x => x.dataset.level)"))
    assert levels <= {"WARNING", "ERROR", "CRITICAL"}, levels
    page.select_option("#log-level", "DEBUG")
    assert page.locator("#logs li").count() > page.locator("#logs li[data-level=WARNING]").count()
    assert page.errors == []
    page.close()


def _the_page_on_a_phone(browser: Any, url: str) -> None:
    page = _open(browser, url, PHONE)
    page.wait_for_function("document.querySelectorAll('#map .place').length > 0", timeout=20_000)
    measured = page.evaluate(
        """() => {
          const panel = document.getElementById('tasks-panel'), table = document.getElementById('tasks');
          const size = (sel) => Math.min(...[...document.querySelectorAll(sel)].map(e => e.getBoundingClientRect().height));
          const map = document.getElementById('map').getBoundingClientRect();
          const gantt = document.getElementById('gantt').getBoundingClientRect();
          return {
            page: [document.documentElement.scrollWidth, window.innerWidth],
            panel: [panel.scrollWidth, panel.clientWidth], table: table.getBoundingClientRect().width,
            map: [map.left, map.right, map.width], gantt: [gantt.left, gantt.right, gantt.width],
            stacked: document.getElementById('map').dataset.stacked,
            placeText: size('#map .place text'), rowText: size('#gantt .row-label'), tickText: size('#gantt .tick text'),
            bars: Math.max(...[...document.querySelectorAll('#gantt .window')].map(e => e.getBoundingClientRect().right))
                  - Math.min(...[...document.querySelectorAll('#gantt .window')].map(e => e.getBoundingClientRect().left)),
          };
        }"""
    )
    print(f"at a phone's width: {measured}")
    assert measured["page"][0] <= measured["page"][1], measured  # the page itself does not scroll sideways
    assert measured["panel"][0] <= measured["panel"][1] and measured["table"] <= PHONE["width"], measured
    assert measured["map"][0] >= 0 and measured["map"][1] <= PHONE["width"] and measured["stacked"] == "true"
    assert measured["gantt"][0] >= 0 and measured["gantt"][1] <= PHONE["width"], measured
    # text a person can read (at least 9 CSS pixels tall), bars across most of the chart's width
    assert min(measured["placeText"], measured["rowText"], measured["tickText"]) >= 9, measured
    assert measured["bars"] >= 0.5 * measured["gantt"][2], measured
    assert page.errors == []
    page.close()


def _the_recording_holds_the_peers_lines(folder: Path, robot: str) -> None:
    from mcap.reader import make_reader

    (recording,) = (folder / "recordings").glob(f"*-{robot}-*.mcap")
    lines, wire = [], 0
    with recording.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=["foxglove/log", f"opportune/{robot}/data/log"]):
            if channel.topic == "foxglove/log":
                log = json.loads(message.data)
                if log.get("file"):  # a peer's own line (the others are made from statuses, decisions ...)
                    lines.append(log)
            else:
                wire += 1
                assert schema is not None and schema.name == "opportune.LogLine"
    assert wire > 0 and lines, (wire, len(lines))
    assert {line["name"] for line in lines} >= {f"{robot}/task", f"{robot}/user"}
