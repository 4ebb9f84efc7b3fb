"""``opportune inspect`` (components/replay/inspect.py) on the committed demo: its summary, JSON lines for scripts."""

from __future__ import annotations

import json

from opportune.components.cli import main
from opportune.components.replay.reading import read_recording
from opportune.components.replay.timeline import timeline
from tests.conftest import ROOT

DEMO = ROOT / "recordings" / "demo.mcap"


def test_inspect_json_is_one_object_per_line(capsys):
    assert main(["inspect", str(DEMO), "--json"]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    kinds = [r["kind"] for r in records]
    assert kinds[0] == "recording" and "channel" in kinds and "task" in kinds
    assert records[0]["deployment"] == "demo" and records[0]["messages"] > 100
    assert records[0]["timezone"] and records[0]["mission_zero"]  # the recorder kept the day
    tasks = {r["task_id"]: r["state"] for r in records if r["kind"] == "task"}
    assert tasks["t1-DeliverDrink"] == "done"


def test_inspect_and_plot_the_committed_demo(tmp_path, capsys):
    assert main(["inspect", str(DEMO)]) == 0
    out = capsys.readouterr().out
    assert "opportune/demo/data/state" in out and "opportune.RobotState" in out
    assert "t1-DeliverDrink" in out and "done" in out
    tl = timeline(read_recording(DEMO))
    assert tl.reschedules and any("added" in r.cause for r in tl.reschedules)
    assert all(
        row.executed for row in tl.rows.values() if not row.subtask_id.startswith("t6-")
    )  # t6 was cancelled
    png = tmp_path / "demo.png"
    assert main(["plot", str(DEMO), "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
