"""``opportune replay --replace`` (components/replay/standin.py): the stand-in launch connects where it is told."""

from __future__ import annotations

import pytest

from tests.conftest import ROOT

DEMO = ROOT / "recordings" / "demo.mcap"


def test_replay_replace_connects_where_it_is_told(monkeypatch, tmp_path):
    from opportune.components.replay import standin
    from opportune.components.replay.reading import read_recording

    seen = {}

    class Stop(Exception):
        pass

    def fake(deployment, peer, **kwargs):
        seen.update(kwargs)
        raise Stop

    monkeypatch.setattr(standin, "StandInLaunch", fake)
    monkeypatch.setenv("OPPORTUNE_DATA_DIR", str(tmp_path))
    args = type("Args", (), {"replace": "subtask", "deployment": None, "record": None, "robot": None,
                             "speed": 1.0, "logs": False, "connect": ["tcp/127.0.0.1:47999"]})()  # fmt: skip
    with pytest.raises(Stop):  # stopped right where the launch would start
        standin.stand_in(read_recording(DEMO), args, [], None)  # type: ignore[arg-type]
    assert seen["connect"] == ["tcp/127.0.0.1:47999"] and seen["data"] == tmp_path
