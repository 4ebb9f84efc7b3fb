"""The commands read a damaged recording (issue 14) and say what they skipped: real processes.

The damage is the issue's: 8 bytes overwritten a third of the way into the committed demo (tests/damaged.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.damaged import damaged_demo

pytestmark = pytest.mark.slow  # every test here starts processes

OPPORTUNE = [sys.executable, "-m", "opportune.components.cli"]


def _opportune(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*OPPORTUNE, *args], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("command", [["inspect"], ["plot", "-o", "demo.png"], ["replay", "--check"]])
def test_the_commands_read_a_damaged_recording_and_say_what_they_skipped(tmp_path, command):
    path, offset = damaged_demo(tmp_path)
    r = _opportune(command[0], str(path), *command[1:], cwd=tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "Traceback" not in out and "ZstdError" not in out.split("skipped")[0], out
    assert "damaged part(s) skipped" in out and "at byte" in out, out
