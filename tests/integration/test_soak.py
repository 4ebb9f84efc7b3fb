"""The soak, shortened for CI: a simulated day of a fleet of two at x1200, peers killed and (where a
private tmpfs can be mounted) the data folder's disk filled for an hour of the morning
(components/bench/soak/, ``opportune bench soak``).  The fleet layer is killed too, once, while it
holds tasks it handed on: restarted, it takes them back from the robots' pools.

Checked: no task lost, held by two robots or told one thing and then another, on the fleet and on
each robot; every process measured from start to end; the recorder said its stop and its start
again once each; the recordings stayed within their files' bounds."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from opportune.components.bench.soak_bench import why_no_tmpfs

pytestmark = pytest.mark.slow  # a deployment of eleven processes for a minute


def test_a_simulated_day_loses_nothing_and_the_recorder_stops_and_starts_once(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "opportune.components.cli", "bench", "soak", "--days", "1", "--robots", "2",
         "--seed", "3", "--out", str(tmp_path), "--limit", "300", "--no-dashboard"],
        capture_output=True, text=True, timeout=420,
    )  # fmt: skip
    print(r.stdout[-4000:], r.stderr[-4000:])
    d = json.loads((tmp_path / "soak-1d-2r.json").read_text())
    assert r.returncode == 0 and d["failure"] is None and d["ended"] == "quiet", d["failure"]
    assert d["asked"] >= d["requests"] > 0 and d["accepted"] > 0
    assert (d["tasks_lost"], d["tasks_held_twice"], d["replies_contradicted"]) == (0, 0, 0)
    assert d["not_ended"] == [] and d["two_subtasks_at_once"] == []
    assert d["robot_tasks_lost"] == [] and d["robot_replies_contradicted"] == []
    killed = [k for k in d["kills"] if "skipped" not in k]
    assert len(killed) == 3 and any(k["peer"] == "user" for k in killed), killed  # the fleet layer among them
    labels = set(d["peers"])
    assert {"user", "recorder"} <= labels and sum(1 for x in labels if x.endswith("/task")) == 2
    assert all(f["samples"] >= 5 for f in d["peers"].values())
    assert d["recording_files_max"] >= 1 and d["journal_bytes_max"] > 0
    if why_no_tmpfs() is None:
        assert d["data_on"].startswith("a tmpfs")
        assert len(d["full_disk"]) == 2  # filled, emptied
        said = [s.split(" ")[0] for s in d["recorder_said"]]
        assert said == ["failure", "opportunity"], d["recorder_said"]  # stopped once, started again once
    else:
        assert d["full_disk"] == []
