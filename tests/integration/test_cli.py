"""The command line as a person uses it: ``opportune up`` in one shell, clients in another.

Real processes: ``opportune up`` of a deployment on a free port (never 7460),
with a time zone and a stated mission start; clients that find it with no
``--connect`` (its state file, in this test's own runtime folder); an honest
``submit`` that waits for the task's first decision; two deployments at once.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import pytest

from tests.conftest import ROOT
from tests.integration.programs import OPPORTUNE, Program, up

pytestmark = pytest.mark.slow  # every test here starts processes

LAYERS = ROOT / "tests" / "fixtures" / "layers.toml"
ZONE = "Asia/Tokyo"  # not the machine's: times of day are the deployment's, not the client's


def run(env: dict[str, str], *args: str, timeout: float = 90) -> subprocess.CompletedProcess[str]:
    r = subprocess.run([*OPPORTUNE, *args], capture_output=True, text=True, env=env, timeout=timeout)
    print(f"$ opportune {' '.join(args)}  -> {r.returncode}\n{r.stdout}{r.stderr}")
    return r


@pytest.fixture
def env(tmp_path: Path) -> dict[str, str]:
    """A runtime folder (state files) and a data folder of this test's own."""
    e = {
        **os.environ,
        "OPPORTUNE_RUNTIME_DIR": str(tmp_path / "run"),
        "OPPORTUNE_DATA_DIR": str(tmp_path / "data"),
    }
    for name in ("OPPORTUNE_CONNECT", "OPPORTUNE_ROBOT"):
        e.pop(name, None)
    return e


@pytest.fixture
def tokyo(tmp_path: Path) -> Path:
    """The layers on a free port, in Tokyo, the mission starting at 10:00 there, a slow clock (x10)."""
    text = LAYERS.read_text().replace('mission_start = "09:00"', 'mission_start = "10:00"')
    assert 'mission_start = "10:00"' in text, "tests/fixtures/layers.toml no longer sets mission_start"
    text = text.replace("speed = 200", f'speed = 10\ntimezone = "{ZONE}"')
    path = tmp_path / "tokyo.toml"
    path.write_text(text)
    return path


@pytest.fixture
def tokyo_up(tokyo: Path, env: dict[str, str]) -> Iterator[Program]:
    deployment = up(tokyo, "it-cli-tokyo", env=env)
    try:
        deployment.wait_for(r"deployment .* up: robot it-cli-tokyo at tcp/127\.0\.0\.1:(\d+)")
        yield deployment
    finally:
        assert deployment.stop() == 0


def test_a_client_finds_the_deployment_on_its_free_port_with_no_connect(tokyo_up, env):
    port = int(tokyo_up.wait_for(r"up: robot it-cli-tokyo at tcp/127\.0\.0\.1:(\d+)").group(1))
    assert port != 7460
    tokyo_up.wait_for(rf"times of day: mission 0:00 is 10:00:00 {ZONE}")
    status = run(env, "status")
    assert status.returncode == 0, status.stderr
    assert re.match(
        r"robot it-cli-tokyo at 10:\d\d \(mission \d+:\d\d\); mission 0:00 is 10:00:00 Asia/Tokyo",
        status.stdout,
    )
    observed = run(env, "observe", "--once", "--json")
    assert observed.returncode == 0, observed.stderr
    frame = json.loads(observed.stdout.splitlines()[0])
    assert frame["robot"] == "it-cli-tokyo" and frame["pool"] is not None  # the snapshot: the pool at once
    when = datetime.fromisoformat(frame["time_of_day"])  # the building's clock: Tokyo, shortly after 10:00
    assert when.utcoffset() == datetime.now(ZoneInfo(ZONE)).utcoffset() and when.hour == 10
    listed = run(env, "list", "deployments")
    assert "tokyo" not in listed.stdout  # a file of one's own is not a built-in, but it runs:
    assert any("it-cli-tokyo" in r["robot"] for r in _states(env))


def _states(env: dict[str, str]) -> list[dict[str, str]]:
    return [json.loads(p.read_text()) for p in Path(env["OPPORTUNE_RUNTIME_DIR"]).glob("*.json")]


def test_submit_waits_for_the_first_decision_scheduled_at_times_of_day(tokyo_up, env):
    r = run(env, "submit", "GoTo", "--owner", "Ann", "--param", "room=Lab", "--window", "10:20-11:00")
    assert r.returncode == 0, r.stdout + r.stderr
    accepted, decided = r.stdout.splitlines()[:2]
    assert re.fullmatch(
        r"accepted: t\d+-GoTo \(GoTo for Ann, window 10:20-11:00 \(mission 20:00-1:00:00\)\)", accepted
    )
    m = re.fullmatch(
        r"scheduled: (t\d+-GoTo), expected (\d\d:\d\d)-(\d\d:\d\d) \(mission (\S+)-(\S+)\)", decided
    )
    assert m, decided
    assert "10:20" <= m.group(2) < m.group(3) <= "11:00"  # within the window, said in Tokyo's time
    # the same as JSON: the window in mission seconds is 10:20 to 11:00 in Tokyo
    j = run(env, "submit", "GoTo", "--owner", "Ann", "--param", "room=Kitchen", "--by", "11:00", "--json")
    assert j.returncode == 0, j.stderr
    reply, status = (json.loads(line) for line in j.stdout.splitlines())
    assert reply["type"] == "accepted" and status["task_id"] == reply["task_id"]
    assert status["state"] == "scheduled" and status["expected_end_s"] <= 3600
    # the user layer's status said the same
    text = run(env, "status").stdout
    assert f"{m.group(1)} " in text and "scheduled" in text


def test_submit_says_a_cancellation_and_its_reason_in_seconds(tokyo_up, env):
    # A window of 30 s for a visit of 60 s: the user layer's check of the task's chain refuses it at
    # once, and says why in seconds (the scheduler's own checks say the same, never in solver units).
    r = run(env, "submit", "GoTo", "--owner", "Ann", "--param", "room=Lab", "--window", "+0:+30")
    assert r.returncode == 4, r.stdout + r.stderr  # refused
    assert "units" not in r.stderr and re.search(r"needs 60 s from mission [\d:]+", r.stderr), r.stderr
    # A window of 2 minutes: the visit fits, the walk to the Lab (7 minutes) does not. Accepted,
    # then cancelled as its first decision: submit waits for it and says so, with the reason.
    r = run(env, "submit", "GoTo", "--owner", "Ann", "--param", "room=Lab", "--window", "+0:+120")
    assert r.returncode == 1, r.stdout + r.stderr  # accepted, then cancelled: not what was asked for
    accepted, decided = r.stdout.splitlines()[:2]
    told = re.match(r"accepted: (t\d+-GoTo) \(GoTo for Ann, window 10:\d\d-10:\d\d", accepted)
    assert told is not None, accepted
    task = told.group(1)
    m = re.fullmatch(rf"cancelled: {task} at 10:\d\d \(mission [\d:]+\): (.+)", decided)
    assert m and "units" not in m.group(1), decided
    # why, in seconds, and its times of day beside the mission times (the walk is what does not fit)
    assert re.search(r"the least travel to it \(\d+ s\)", m.group(1)), decided
    assert re.search(r"latest end, mission [\d:]+ \(10:\d\d\)", m.group(1)), decided
    # the user layer's status says the same (the pool holds mission times; the client adds the day's)
    status = run(env, "status", "--json")
    pooled = {p["task"]["id"]: p for p in json.loads(status.stdout)["pool"]["tasks"]}
    said = re.sub(r"(mission [\d:]+) \([\d:]+\)", r"\1", m.group(1))
    assert pooled[task]["state"] == "cancelled" and pooled[task]["reason"] == said


def test_no_wait_rejected_and_unreachable_each_have_their_exit_code(tokyo_up, env, tmp_path):
    quick = run(env, "submit", "GoTo", "--owner", "Ann", "--param", "room=Lab", "--by", "+1h", "--no-wait")
    assert (
        quick.returncode == 0
        and quick.stdout.startswith("accepted: ")
        and len(quick.stdout.splitlines()) == 1
    )
    refused = run(env, "submit", "GoTo", "--owner", "Ann", "--param", "room=Attic", "--by", "+1h")
    assert refused.returncode == 4 and "unknown location 'Attic'" in refused.stderr
    over = run(env, "submit", "GoTo", "--owner", "Ann", "--param", "room=Lab", "--window", "08:00-09:00")
    assert over.returncode == 2 and "before now" in over.stderr  # said in Tokyo's times, nothing sent
    gone = run({**env, "OPPORTUNE_RUNTIME_DIR": str(tmp_path / "empty")}, "status")
    assert gone.returncode == 3 and "no deployment" in gone.stderr
    logs = run(env, "logs", "user", "--no-follow", "--lines", "200")
    assert logs.returncode == 0 and "accepted t" in logs.stdout


def test_a_client_with_no_state_file_says_the_deployments_times_of_day(tokyo_up, env, tmp_path):
    """A client on another machine: no state file, another time zone of its own. The launcher
    tells the clock and the building's day on srv/clock, so it says Tokyo's times all the same."""
    endpoint = tokyo_up.wait_for(r"up: robot it-cli-tokyo at (tcp/127\.0\.0\.1:\d+)").group(1)
    elsewhere = {**env, "OPPORTUNE_RUNTIME_DIR": str(tmp_path / "elsewhere"), "TZ": "America/Lima"}
    where = ["--robot", "it-cli-tokyo", "--connect", endpoint]
    status = run(elsewhere, "status", *where)
    assert status.returncode == 0, status.stderr
    assert re.match(r"robot it-cli-tokyo at 10:\d\d \(mission \d+:\d\d\); mission 0:00 is 10:00:00 Asia/Tokyo",
                    status.stdout), status.stdout  # fmt: skip
    # a window said in times of day, read in Tokyo's (the launcher's), and the decision said so
    r = run(elsewhere, "submit", "GoTo", "--owner", "Ann", "--param", "room=Lab", "--window", "10:20-11:00", *where)
    assert r.returncode == 0, r.stdout + r.stderr
    assert re.match(r"accepted: t\d+-GoTo \(GoTo for Ann, window 10:20-11:00 \(mission 20:00-1:00:00\)\)", r.stdout)
    assert re.search(r"scheduled: t\d+-GoTo, expected 10:\d\d-1[01]:\d\d", r.stdout), r.stdout
    # a window from now, which needs the mission time now: the clock's, not a snapshot's
    r = run(elsewhere, "submit", "GoTo", "--owner", "Ann", "--param", "room=Kitchen", "--by", "+40m", "--no-wait", *where)
    assert r.returncode == 0 and re.match(r"accepted: .*window 10:\d\d-1[01]:\d\d", r.stdout), r.stdout
    observed = run(elsewhere, "observe", "--once", "--json", *where)
    assert observed.returncode == 0, observed.stderr
    when = datetime.fromisoformat(json.loads(observed.stdout.splitlines()[0])["time_of_day"])
    assert when.utcoffset() == datetime.now(ZoneInfo(ZONE)).utcoffset() and when.hour in (10, 11)
    # and nothing to reach: said at once, exit code 3 (not a traceback, not the whole --timeout)
    gone = run(elsewhere, "status", "--robot", "it-cli-tokyo", "--connect", "tcp/127.0.0.1:1", "--timeout", "1")
    assert gone.returncode == 3 and "could not connect to tcp/127.0.0.1:1" in gone.stderr, gone.stderr


def test_two_deployments_at_once_a_client_asks_which(tokyo, env):
    a = up(tokyo, "it-cli-two-a", env=env)
    b = up(LAYERS, "it-cli-two-b", env=env)
    try:
        a.wait_for(r"up: robot it-cli-two-a")
        b.wait_for(r"up: robot it-cli-two-b")
        both = run(env, "status")
        assert both.returncode == 2, both.stdout  # no terminal to ask on: it names both, guesses neither
        assert "2 deployments are running" in both.stderr
        assert "tokyo (robot it-cli-two-a" in both.stderr and "layers (robot it-cli-two-b" in both.stderr
        by_name = run(env, "status", "--deployment", "layers")
        assert by_name.returncode == 0 and by_name.stdout.startswith("robot it-cli-two-b at")
        by_robot = run({**env, "OPPORTUNE_ROBOT": "it-cli-two-a"}, "status")
        assert by_robot.returncode == 0 and by_robot.stdout.startswith("robot it-cli-two-a at 10:")
        again = up(tokyo, "it-cli-two-a", env=env)  # the same deployment and robot twice: refused
        assert again.process.wait(timeout=60) == 2
        again.reader.join(timeout=5)
        assert "is already up" in "\n".join(again.lines)
    finally:
        assert a.stop() == 0
        assert b.stop() == 0
    assert _states(env) == []  # each removed its state file as it stopped
