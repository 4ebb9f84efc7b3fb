"""``opportune bench fuzz`` against its own deployment: every query answered, no peer down."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow  # every test here starts processes


def test_a_burst_of_broken_inputs_crashes_nothing_and_every_query_is_answered(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "opportune.components.cli",
        "bench",
        "fuzz",
        "--inputs",
        "600",
        "--seed",
        "3",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    print(r.stdout, r.stderr)
    assert r.returncode == 0, r.stdout + r.stderr
    assert re.search(r"fuzz: 600 broken inputs", r.stdout)
    assert "crashes: 0;" in r.stdout and "still takes a task: yes" in r.stdout
    assert not re.search(r"[1-9]\d* unanswered", r.stdout)
    assert "undecodable" not in r.stdout
    # each peer counted what it refused, and none of it raised in a handler
    for peer in ("scheduler", "subtask", "user"):
        m = re.search(rf"{peer}\s+exit 0: rejected (\d+) inputs, 0 errors handled", r.stdout)
        assert m and int(m.group(1)) > 0, r.stdout
