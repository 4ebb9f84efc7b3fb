"""The recorder peer's file naming (components/recorder/peer.py): a restarted recorder never writes over its last file."""

from __future__ import annotations


def test_a_restarted_recorder_never_writes_over_its_previous_file(tmp_path):
    from datetime import datetime

    from opportune.components.recorder.peer import RecorderConfig, recording_path

    config = RecorderConfig(robot="r", name="recorder", folder=str(tmp_path), deployment="office.toml")
    now = datetime(2026, 12, 12, 15, 0, 0)
    first = recording_path(config, now)
    first.write_bytes(b"the first run's recording")
    second = recording_path(config, now)  # the same second
    assert second != first and second.name == "office-r-20261212-150000-1.mcap"
    assert first.read_bytes() == b"the first run's recording"
