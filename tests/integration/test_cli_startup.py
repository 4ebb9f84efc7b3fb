"""The command line as a fresh process: ``--version`` and ``--help`` load no solver, no MCAP, no web stack
(checked by the modules a fresh interpreter loaded, not by a timing); shell completion.

Each group of commands registers its arguments from a module that imports only what argparse needs; what
a command runs is imported when it runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow  # every test here starts processes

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


def test_shell_completion_completes_commands_and_choices(tmp_path):
    script = subprocess.run(
        [sys.executable, "-m", "opportune", "completion", "bash"], capture_output=True, text=True
    )
    assert script.returncode == 0 and "complete " in script.stdout and "opportune" in script.stdout
    out = tmp_path / "completions"
    env = {**os.environ, "_ARGCOMPLETE": "1", "COMP_LINE": "opportune list ", "COMP_POINT": "15",
           "_ARGCOMPLETE_STDOUT_FILENAME": str(out)}  # fmt: skip
    subprocess.run([sys.executable, "-m", "opportune"], env=env, timeout=60, check=True)
    offered = out.read_text()
    assert "deployments" in offered and "recordings" in offered


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["bench", "--help"], ["bench", "policies", "--help"]])
def test_the_version_and_the_help_load_no_heavy_library(argv):
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout.splitlines()[-1]))
    assert "argparse" in loaded and "opportune" in loaded  # the probe saw the command line itself
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


# the other groups of commands and what only they need: a client command loads none of them
OTHER_GROUPS = ("opportune.components.bench", "opportune.components.demo", "opportune.components.replay",
                "opportune.components.observer", "opportune.components.dashboard", "opportune.components.foxglove",
                "opportune.components.security", "opportune.components.listing", "opportune.components.domain.pool",
                "opportune.components.scheduler", "importlib.metadata")  # fmt: skip
LOADED = PROBE.replace("{m.split(\".\")[0] for m in sys.modules}", "set(sys.modules)")


@pytest.mark.parametrize("argv", [["submit", "--help"], ["-q", "status", "--help"], ["cancel", "--help"]])
def test_a_client_command_builds_its_own_parser_alone(argv):
    """submit, cancel and status are scripted (a robot's software calls them): their start-up is
    most of their answer's time, so they import no other group's arguments (bench/README.md, `bench cli`)."""
    done = subprocess.run([sys.executable, "-c", LOADED, *argv], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout.splitlines()[-1]))
    assert "opportune.components.launcher.clients" in loaded
    others = sorted(m for m in loaded if m.startswith(OTHER_GROUPS))
    assert not others, others
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))
