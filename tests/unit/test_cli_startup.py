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
         "playwright", "foxglove", "ortools", "rich", "numpy")  # fmt: skip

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


@pytest.mark.parametrize("command", ["submit", "cancel", "status"])
def test_a_client_command_alone_has_the_same_arguments_and_help(command):
    from opportune.components.cli import _parser

    def help_of(parser):
        sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
        return sub.choices[command].format_help()

    assert help_of(_parser(only_clients=True)) == help_of(_parser())
