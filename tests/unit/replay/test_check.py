"""``opportune replay --check`` (components/replay/check.py): every recorded decision of the committed demo made
again, a changed one reported, JSON lines for scripts."""

from __future__ import annotations

import json

import pytest

from opportune.components.cli import main
from opportune.components.replay.check import check, compare
from opportune.components.replay.reading import read_recording
from opportune.schemas.solve import Optimal, TimeLimitFeasible
from tests.conftest import ROOT

DEMO = ROOT / "recordings" / "demo.mcap"

# The committed demo is a recording of 0.1, whose flat solve replies are read with a warning until
# 0.4 (tests/unit/schemas/test_solve.py checks that warning): expected here, sixty times a run.
pytestmark = pytest.mark.filterwarnings("ignore:a SolveReply in the flat form of 0.1:DeprecationWarning")


def test_replay_check_json_is_one_object_per_decision_then_a_summary(capsys):
    assert main(["replay", str(DEMO), "--check", "--json"]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    decisions, summary = records[:-1], records[-1]
    assert decisions and all(r["kind"] == "decision" and r["same"] for r in decisions)
    assert summary == {"kind": "summary", "decisions": len(decisions), "different": 0, "notes": []}


def test_check_re_makes_every_recorded_decision_of_the_committed_demo(capsys):
    rec = read_recording(DEMO)
    decisions, problems = check(rec)
    assert len(decisions) >= 10 and not problems
    assert [d for d in decisions if d.differences] == []
    assert main(["replay", str(DEMO), "--check"]) == 0
    assert "0 different" in capsys.readouterr().out


def test_a_changed_decision_is_reported():
    a = Optimal(objective=10)
    b = TimeLimitFeasible(objective=12)
    diffs = compare(a, b)
    assert any("objective 10 -> 12" in d for d in diffs) and any("time limit" in d for d in diffs)
