"""The one process harness of the integration tests: a program as its own
process, its output kept line by line as it comes, a line waited for (never a
sleep), stopped as a person stops it, its output printed when it stops (pytest
shows it when the test fails).

``Program.opportune(...)`` is an ``opportune`` command; ``up(...)`` is
``opportune up`` of a deployment file on a free port."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TypeVar

from tests.conftest import until

OPPORTUNE = [sys.executable, "-m", "opportune"]
T = TypeVar("T")


class Program:
    """A program as its own process, its output (stdout and stderr) kept line by line."""

    def __init__(self, name: str, argv: Sequence[str], *, cwd: Path | None = None,
                 env: dict[str, str] | None = None, stdin: bool = False) -> None:  # fmt: skip
        self.name = name
        self.lines: list[str] = []
        # output unbuffered: each line as it is said; with ``cwd``, runs write their data
        # (recordings, journals) there: its data folder (runtime/datadir.py)
        data = {"OPPORTUNE_DATA_DIR": str(cwd)} if cwd is not None else {}
        environment = {**os.environ, "PYTHONUNBUFFERED": "1", **data, **(env or {})}
        self.process = subprocess.Popen(
            list(argv),
            cwd=cwd,
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=environment,
        )
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    @classmethod
    def opportune(cls, *args: str, name: str = "", cwd: Path | None = None,
                  env: dict[str, str] | None = None, stdin: bool = False) -> Program:  # fmt: skip
        """``opportune ARGS``."""
        return cls(name or f"opportune {args[0]}", [*OPPORTUNE, *args], cwd=cwd, env=env, stdin=stdin)

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line.rstrip("\n"))

    @property
    def text(self) -> str:
        return "\n".join(self.lines)

    def find(self, pattern: str, since: int = 0) -> re.Match[str] | None:
        """The first line from ``since`` on that matches ``pattern``."""
        return next((m for line in list(self.lines[since:]) if (m := re.search(pattern, line))), None)

    def exited(self) -> str:
        """Why this program can no longer say anything, or "" while it runs."""
        code = self.process.poll()
        return "" if code is None else f"{self.name} exited ({code}); output:\n{self.text}"

    def wait_for(self, pattern: str, timeout_s: float = 60.0, since: int = 0,
                 running: Iterable[Program] = ()) -> re.Match[str]:  # fmt: skip
        """The first line matching ``pattern``; the test fails at once when this program
        (or one of ``running``) exits first, or at ``timeout_s``, showing the output."""
        # a line said just before the exit is still a line said: find() is asked first
        found = until(f"{self.name} to say {pattern!r}", lambda: self.find(pattern, since), timeout_s,
                      failed=exited_of([self, *running]), seen=lambda: "output:\n" + self.text)  # fmt: skip
        assert found is not None  # until returns once the line is found
        return found

    def pids(self) -> dict[str, int]:
        """The peers ``opportune up`` said it started, by name."""
        return {m.group(1): int(m.group(2)) for line in list(self.lines)
                if (m := re.match(r"started (\S+) \(\w+, pid (\d+)\)", line))}  # fmt: skip

    def send(self, line: str) -> None:
        assert self.process.stdin is not None, f"{self.name} was started without stdin"
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 30.0, shown: int | None = None) -> int:
        """Stop it with ``sig`` (Ctrl-C by default; its stdin closed first), killed after
        ``timeout_s``; its output printed (the last ``shown`` lines, else all); its exit code."""
        if self.process.poll() is None:
            if self.process.stdin is not None:
                self.process.stdin.close()  # a program reading its stdin stops at its end
            self.process.send_signal(sig)
        try:
            code = self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            code = self.process.wait()
        self.reader.join(timeout=5)  # its last lines
        print(f"----- {self.name} (exit {code}) -----\n" + "\n".join(self.lines[-shown if shown else 0 :]))
        return code

    def kill(self) -> int:
        """SIGKILL: nothing of it may clean up (what it started must notice by itself)."""
        if self.process.poll() is None:
            self.process.kill()
        return self.process.wait()


def exited_of(programs: Iterable[Program]) -> Callable[[], str]:
    """A ``failed`` for tests/conftest.py's ``until``: what of ``programs`` has exited."""
    watched = list(programs)
    return lambda: ", ".join(reason for p in watched if (reason := p.exited()))


def up(deployment: Path, robot: str, *extra: str, cwd: Path | None = None,
       env: dict[str, str] | None = None) -> Program:  # fmt: skip
    """``opportune up DEPLOYMENT --robot ROBOT --port 0 EXTRA...``."""
    return Program.opportune("up", str(deployment), "--robot", robot, "--port", "0", *extra, cwd=cwd, env=env,
                             name="opportune up")  # fmt: skip
