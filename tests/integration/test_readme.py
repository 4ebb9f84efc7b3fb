"""The README's command block, as written, from a fresh non-editable install in an empty folder.

A wheel of this checkout is installed into a new virtual environment (its
dependencies come from the test's own environment, so nothing is fetched),
and each line of the block runs there from an empty folder, in order, as a
person would type it: ``opportune up`` in the background ("another shell"),
``observe``, ``logs`` and ``attach`` until they show what they are for and
get Ctrl-C.  Only the lines for a deployment over several hosts are left
out (they need a second host).  The state files go to a runtime folder of
this test's own and every deployment runs with a robot name of its own
(``OPPORTUNE_ROBOT``) on a free port (the built-in files' default).
The benchmarks' block is checked against the parser (each takes minutes to
hours): every line names real options.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import threading
from pathlib import Path

import pytest

from tests.conftest import ROOT, until

pytestmark = pytest.mark.slow  # every test here starts processes

HOSTS = "on the hosts of a deployment over hosts"  # lines that need a second host say so
BACKGROUND = {"up": r"up: robot ", "observe": r"^--- frame 1 ---", "logs": r"\S", "attach": r"^attached "}


def blocks() -> list[list[str]]:
    """The ``sh`` blocks of the README's "What you can do now" section, one command per line."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## What you can do now", 1)[1].split("\n## ", 1)[0]
    return [
        [line for line in block.splitlines() if line.strip()]
        for block in re.findall(r"```sh\n(.*?)```", section, flags=re.S)
    ]


def test_the_benchmark_lines_name_real_options():
    from opportune.components.cli import _parser

    commands, benches = blocks()
    assert benches and all(line.startswith("opportune bench ") for line in benches)
    for line in benches:
        args = _parser().parse_args(shlex.split(line, comments=True)[1:])  # exits (fails) on a bad option
        assert hasattr(args, "run"), line


class Program:
    """One command in the background, its output collected line by line."""

    def __init__(self, argv: list[str], cwd: Path, env: dict[str, str]) -> None:
        self.argv = argv
        self.lines: list[str] = []
        self.process = subprocess.Popen(
            argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, pattern: str, timeout_s: float = 90.0) -> None:
        def exited() -> str:
            code = self.process.poll()
            return "" if code is None else f"{self.argv} exited {code}:\n{self.text}"

        until(f"{self.argv}: a line matching {pattern!r}", lambda: any(re.search(pattern, line) for line in list(self.lines)),
              timeout_s, failed=exited, seen=lambda: self.text)  # fmt: skip

    def stop(self) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)  # Ctrl-C
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
        self.reader.join(timeout=5)
        return self.process.wait()

    @property
    def text(self) -> str:
        return "\n".join(self.lines)


@pytest.fixture
def installed(installed_venv: Path) -> Path:
    return installed_venv


def test_the_readme_command_block_works_as_written_in_an_empty_folder(installed, tmp_path):
    commands, _ = blocks()
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {
        **os.environ,
        "PATH": f"{installed / 'bin'}{os.pathsep}{os.environ['PATH']}",
        "OPPORTUNE_RUNTIME_DIR": str(tmp_path / "run"),
        "XDG_DATA_HOME": str(tmp_path / "share"),  # the per-user data folder, outside any checkout
        "OPPORTUNE_ROBOT": f"readme-{os.getpid()}",
        "PYTHONUNBUFFERED": "1",
    }
    for name in ("OPPORTUNE_DATA_DIR", "OPPORTUNE_CONNECT", "VIRTUAL_ENV", "PYTHONPATH"):
        env.pop(name, None)
    ran, skipped, background = [], [], []
    try:
        for line in commands:
            if HOSTS in line:
                skipped.append(line)
                continue
            argv = shlex.split(line, comments=True)
            assert argv[0] == "opportune", line
            command = argv[1] if len(argv) > 1 else ""
            if command in BACKGROUND:
                program = Program(argv, empty, env)
                program.wait_for(BACKGROUND[command])
                if command == "up":
                    background.append(program)  # up until the end: "from another shell"
                else:
                    code = program.stop()
                    assert code == 0, f"{line}\n-> {code}\n{program.text}"
                ran.append(line)
                continue
            r = subprocess.run(argv, cwd=empty, env=env, capture_output=True, text=True, timeout=300)
            print(f"$ {line}\n-> {r.returncode}\n{r.stdout[-3000:]}{r.stderr[-3000:]}")
            assert r.returncode == 0, f"{line}\n-> {r.returncode}\n{r.stdout}\n{r.stderr}"
            check(argv, r.stdout)
            ran.append(line)
    finally:
        codes = [p.stop() for p in reversed(background)]
        for p in background:
            print(f"----- {' '.join(p.argv)} -----\n{p.text[-5000:]}")
    assert codes == [0] * len(background), codes
    assert len(skipped) == 2 and len(ran) == len(commands) - 2
    share = tmp_path / "share" / "opportune"
    assert list((share / "recordings").glob("demo-readme-*.mcap")), "the demo recorded into the data folder"
    assert (empty / "demo.png").is_file() and (empty / "schemas" / "json").is_dir()
    assert sorted(p.name for p in empty.iterdir()) == ["credentials", "demo.png", "schemas"]  # nothing else


def check(argv: list[str], out: str) -> None:
    """What a few lines must say, beyond exiting 0."""
    line = " ".join(argv[1:])
    if line == "--version":
        assert out.startswith("opportune ")
    elif line.startswith("submit DeliverDrink"):
        assert re.search(r"^scheduled: t1-DeliverDrink, expected \d\d:\d\d-\d\d:\d\d", out, re.M), out
    elif line.startswith("submit GoTo"):
        assert re.search(r"^scheduled: t2-GoTo, expected (09|1[01]):\d\d-", out, re.M), out
    elif line == "status":
        assert "t1-DeliverDrink" in out and "mission 0:00 is 09:00:00" in out
    elif line.startswith("list deployments"):
        assert re.search(r"^office .*\[running: robot readme-", out, re.M), out
    elif line.startswith("solve coffee") and "--json" not in line:
        assert re.search(r"^solution: ", out, re.M), out
    elif line.startswith("foxglove --check"):
        assert "every panel finds what it reads" in out, out
    elif line == "demo":  # the summary says each task's end at the time its timeline line said it
        # every task to its end: the coffee done, Zed unknown, the printout cancelled by its owner
        assert re.search(r"t1-DeliverDrink\s+done", out), out
        assert all(f" {state}" in out for state in ("scheduled", "start", "end", "world")), out
        assert re.search(r"t\d+-DeliverDrink\s+rejected", out) and re.search(r"t\d+-GoTo\s+cancelled .*printout", out)
        assert re.search(r"submission to 'scheduled': median \d+ ms, max \d+ ms", out)
        assert re.search(r"stopped \d+ peers cleanly", out)
        said = {
            m["task"]: m["t"]
            for m in re.finditer(r"^\s*(?P<t>[\d:]+)  task\s+(?P<task>t\d+-\w+): \w+", out, re.M)
        }
        summary = dict(re.findall(r"^  (t\d+-\w+)\s+\w+\s+at\s+([\d:]+)", out.split("summary:", 1)[1], re.M))
        assert summary and summary == {task: said[task] for task in summary}, (summary, said)
