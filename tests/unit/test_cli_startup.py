"""The command line starts light: ``--version`` and ``--help`` load no solver, no MCAP, no web stack.

Each group of commands registers its arguments from a module that imports only
what argparse needs; what a command runs is imported when it runs.  Checked
in a fresh interpreter, by the modules it loaded (not by a timing).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

# what a command may need, none of which printing the version or the help should load
HEAVY = ("pyomo", "highspy", "mcap", "jsonschema", "cryptography", "litestar", "uvicorn", "matplotlib",
         "playwright", "foxglove", "ortools", "rich", "numpy", "rclpy", "geometry_msgs", "action_msgs")  # fmt: skip

PROBE = """
import contextlib, io, json, sys
from opportune.components.cli import main
with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
    main(sys.argv[1:])
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))
"""


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["bench", "--help"], ["bench", "policies", "--help"]])
def test_the_version_and_the_help_load_no_heavy_library(argv):
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout.splitlines()[-1]))
    assert "argparse" in loaded and "opportune" in loaded  # the probe saw the command line itself
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))
