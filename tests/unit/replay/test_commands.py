"""The replay commands' arguments (components/replay/commands.py): a recording by name is the data folder's newest."""

from __future__ import annotations

import os

from opportune.components.cli import main
from tests.conftest import ROOT

DEMO = ROOT / "recordings" / "demo.mcap"


def test_a_recording_by_name_is_the_data_folders_newest(tmp_path, monkeypatch, capsys):
    from opportune.components.replay.commands import recording_path

    monkeypatch.setenv("OPPORTUNE_DATA_DIR", str(tmp_path))
    folder = tmp_path / "recordings"
    folder.mkdir()
    old, new = folder / "demo-r1-20260101-090000.mcap", folder / "demo-r1-20260101-100000.mcap"
    old.write_bytes(DEMO.read_bytes())
    new.write_bytes(DEMO.read_bytes())
    os.utime(old, (1, 1))
    assert recording_path("demo") == new
    assert main(["list", "recordings"]) == 0 and new.stem in capsys.readouterr().out
