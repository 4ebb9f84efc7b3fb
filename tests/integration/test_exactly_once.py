"""Exactly once, quotas and days with real processes (issue 25, items 3, 4, 6): a deployment
whose building is in Madrid, its mission starting on the evening before the clocks go forward.

- the same request id submitted again, and at once from three command lines, is one task;
- the task layer frozen (SIGSTOP) while submits wait: their answers are late, then lost to
  clients that gave up (a timeout), and each retry of the same id is answered with the task
  the first made: the pool holds each once;
- an owner's quota refuses the fourth task, naming the owner, and another owner's is taken;
- the mission starts at 01:55 on the night the clocks go forward (02:00 CET is 03:00 CEST):
  the status's time of day jumps with them, and ``--by "tomorrow 09:00"`` is Monday 09:00
  on the building's clock, 30 h 5 min of mission time later (not 31 h 5 min)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from collections import Counter
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import pytest

from tests.integration.programs import OPPORTUNE, Program, up
from tests.integration.test_cli import LAYERS, env, run  # noqa: F401  (env: a fixture)

pytestmark = pytest.mark.slow  # processes

ROBOT = "it-once"
GOTO = ["GoTo", "--owner", "Ann", "--param", "room=Lab"]


@pytest.fixture
def madrid(tmp_path: Path, env: dict[str, str]) -> Iterator[Program]:  # noqa: F811
    text = LAYERS.read_text().replace('mission_start = "09:00"', 'mission_start = "2026-03-29T01:55"\ntimezone = "Europe/Madrid"')
    text = text.replace("speed = 200", "speed = 20")
    text = text.replace("config = { options = { time_limit_s = 2.0, gap = 0.05 } }",
                        "config = { options = { time_limit_s = 2.0, gap = 0.05 }, quota_per_owner = 3 }")  # fmt: skip
    path = tmp_path / "madrid.toml"
    path.write_text(text)
    deployment = up(path, ROBOT, env=env)
    try:
        deployment.wait_for(rf"deployment .* up: robot {ROBOT} at tcp/127\.0\.0\.1:(\d+)")
        yield deployment
    finally:
        assert deployment.stop() == 0


def _accepted(r: subprocess.CompletedProcess[str]) -> str:
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"accepted: (t\d+-\w+)", r.stdout)
    assert m, r.stdout
    return m.group(1)


def _pool(env: dict[str, str]) -> list[dict]:  # noqa: F811
    r = run(env, "status", "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)["pool"]["tasks"]


def test_retries_are_one_task_quotas_say_whose_and_tomorrow_is_on_the_buildings_clock(madrid, env):  # noqa: F811
    # the same id again: the first answer
    #
    first = _accepted(run(env, "submit", *GOTO, "--window", "tomorrow 08:00/tomorrow 09:00", "--no-wait", "--request-id", "once-1"))
    again = run(env, "submit", *GOTO, "--window", "tomorrow 08:00/tomorrow 09:00", "--no-wait", "--request-id", "once-1")
    assert _accepted(again) == first
    # Monday 09:00 CEST is 30 h 5 min after Sunday 01:55 CET (the night lost an hour)
    assert "-Mon 30 Mar 09:00 (mission " in again.stdout and "-30:05:00)" in again.stdout, again.stdout
    # three command lines at once, one id
    procs = [subprocess.Popen([*OPPORTUNE, "submit", *GOTO, "--window", "20000:40000", "--no-wait", "--request-id", "once-2"],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(3)]  # fmt: skip
    outs = [p.communicate(timeout=90) for p in procs]
    ids = {re.search(r"accepted: (t\d+-\w+)", out).group(1) for out, _ in outs if "accepted" in out}  # type: ignore[union-attr]
    assert len(ids) == 1 and all(p.returncode == 0 for p in procs), outs

    # the task layer frozen: the answers come late, to clients that gave up; their retries get the first answer
    task = madrid.pids()["task"]
    os.kill(task, signal.SIGSTOP)
    try:
        late = [subprocess.Popen([*OPPORTUNE, "submit", "GoTo", "--owner", owner, "--param", "room=Lab", "--window", "20000:50000", "--no-wait", "--request-id", rid,
                                  "--timeout", "2", "--attempts", "1"], env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True) for rid, owner in (("once-3", "Ann"), ("once-3", "Ann"), ("once-4", "Cy"))]  # fmt: skip
        gave_up = [p.communicate(timeout=60) for p in late]
        assert all(p.returncode != 0 for p in late), gave_up  # no answer within 2 s: nothing said
    finally:
        os.kill(task, signal.SIGCONT)
    time.sleep(2)  # the task layer takes what waited (and saves it): the answers are lost
    for rid, owner in (("once-3", "Ann"), ("once-4", "Cy")):
        _accepted(run(env, "submit", "GoTo", "--owner", owner, "--param", "room=Lab", "--window", "20000:50000", "--no-wait",
                      "--request-id", rid, "--timeout", "20"))  # fmt: skip

    # an owner's quota (3): Ann holds 3 tasks not done (once-1, once-2, once-3)
    refused = run(env, "submit", "GoTo", "--owner", "Ann", "--param", "room=Kitchen", "--by", "+2h", "--no-wait")
    assert refused.returncode == 4, refused.stdout + refused.stderr
    assert "owner 'Ann' already holds" in refused.stdout + refused.stderr and "quota" in refused.stdout + refused.stderr
    _accepted(run(env, "submit", "GoTo", "--owner", "Bob", "--param", "room=Kitchen", "--by", "+2h", "--no-wait"))

    pool = _pool(env)
    held = Counter(p["task"].get("request_id") for p in pool)
    assert {rid: held[rid] for rid in ("once-1", "once-2", "once-3", "once-4")} == dict.fromkeys(
        ("once-1", "once-2", "once-3", "once-4"), 1), pool  # fmt: skip
    assert len(pool) == 5  # and Bob's: nothing else was made

    # the building's clock went forward during the run: what status says is Madrid's time for its
    # mission time (checked last: at 20x the mission is about 7 minutes in by now, so the wait for
    # it, 15 s of wall time when this came first, is short or none)
    madrid.wait_for(r"times of day: mission 0:00 is 01:55:00 Europe/Madrid")
    deadline = time.monotonic() + 60
    while True:
        status = run(env, "status")
        m = re.match(r"robot it-once at (\d\d:\d\d) \(mission (\d+):(\d\d)\)", status.stdout)
        assert m, status.stdout
        minutes = int(m.group(2))
        if minutes >= 7 or time.monotonic() > deadline:
            break
        time.sleep(2)
    zone = ZoneInfo("Europe/Madrid")  # (an aware datetime's + is wall-clock arithmetic: add on the POSIX time)
    origin = datetime(2026, 3, 29, 1, 55, tzinfo=zone).timestamp()
    said = datetime.fromtimestamp(origin + minutes * 60 + int(m.group(3)), tz=zone)
    assert minutes >= 7 and m.group(1) == f"{said:%H:%M}"
    assert m.group(1).startswith("03:")  # 02:02 does not exist that night: it is 03:02 CEST
