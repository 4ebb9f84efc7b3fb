"""Opportune's scheduler on a CPU clock: ``opportune bench solve --clock cpu``.

The scheduler measures its time limit with ``time.perf_counter`` (the
searches' deadlines, the MIP's share, the first schedule's time), that is
in wall seconds; on a shared machine a solve then gets fewer seconds of
work the busier the machine is, and "a schedule within 2 s" says as much
about the other engineers' runs as about the scheduler.  For an A/B of two
versions on such a machine the bench can instead run the scheduler in a
worker process of its own whose ``time.perf_counter`` *is*
``time.process_time`` (the CPU seconds of that process, every thread of it,
user and system), set before the scheduler is imported: every limit, share
and time the scheduler reads or reports is then that process's CPU time,
and the scheduler's code is the one a robot runs (nothing in
components/scheduler/ knows about it).

What the CPU clock does not cover, so it is said in every report
(bench/README.md, "bench solve"):

- HiGHS (the MIP) keeps its own limit, on its own wall clock: the scheduler
  hands it what is left of the deadline, which here is CPU seconds, and
  HiGHS spends them as wall seconds, so on a loaded machine the MIP gets
  fewer CPU seconds than its share (the time reported still counts the CPU
  it did use: it runs in the worker's process).  Opportune's own solver only
  builds the MIP for pools of up to MIP_MAX_SUBTASKS (16) subtasks that the
  searches left open; ``paper`` (the paper's formulation, HiGHS alone after a
  start) is mostly HiGHS, so ``--clock cpu`` changes little for it.
- A loaded machine still slows the CPU work itself a little (shared caches,
  memory bandwidth, a core's other hyperthread): CPU seconds depend far less
  on the load than wall seconds, not at all is not claimed.
- Reading the CPU clock costs more than ``perf_counter`` (about 1 µs
  against 0.05 µs on this machine); the scheduler reads its clock every so
  many steps, so this costs it a little of its budget (under 1 % on pools
  of 50 and 200 at 2 s).
- CP-SAT and the other baselines stay in the bench's process on the wall
  clock (their own limits are wall seconds).

One worker per run solves one pool at a time, the bench waiting for each
reply: never two solves at once, as on the wall clock.  The pipe carries
pickles (the scheduler's own worker sends the same structs that way).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass
from types import TracebackType
from typing import BinaryIO

from opportune.schemas.map import Map
from opportune.schemas.solve import SolveOptions, SolveReply
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

# What the worker says first, once its clock is the CPU's and the scheduler is imported.
READY = "cpu clock: time.perf_counter is time.process_time"
# Its name, run as ``python -m`` (``__name__`` is ``__main__`` there).
MODULE = "opportune.components.bench.cpu_clock"


@dataclass(frozen=True)
class Solved:
    """A worker's answer: the reply, and the CPU and wall seconds ``plan`` took."""

    reply: SolveReply
    cpu_s: float
    wall_s: float


class CpuClockScheduler:
    """The scheduler in a worker process on the CPU clock; a context manager
    (the worker ends when it closes).  ``plan`` solves one pool there."""

    def __init__(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", MODULE], stdin=subprocess.PIPE, stdout=subprocess.PIPE
        )
        hello = self._receive()
        if hello != READY:
            self.close()
            raise RuntimeError(f"the CPU-clock worker did not start as expected: it said {hello!r}")

    def plan(
        self, subtasks: list[Subtask], building: Map, state: RobotState, now_s: int, options: SolveOptions
    ) -> Solved:
        assert self.process.stdin is not None
        pickle.dump((subtasks, building, state, now_s, options), self.process.stdin)
        self.process.stdin.flush()
        answer = self._receive()
        if isinstance(answer, str):
            raise RuntimeError(f"the CPU-clock worker failed: {answer}")
        assert isinstance(answer, Solved)
        return answer

    def _receive(self) -> object:
        assert self.process.stdout is not None
        try:
            return pickle.load(self.process.stdout)
        except EOFError:
            code = self.process.wait()
            raise RuntimeError(f"the CPU-clock worker ended (exit code {code}); its error is above") from None

    def close(self) -> None:
        if self.process.stdin is not None and not self.process.stdin.closed:
            self.process.stdin.close()  # the worker ends at the end of its input
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()

    def __enter__(self) -> CpuClockScheduler:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def serve(requests: BinaryIO, answers: BinaryIO) -> None:
    """The worker: the clock first, then the scheduler, then one solve per request."""
    # before the scheduler is imported, so that even a module that took the
    # function itself (``from time import perf_counter``) gets the CPU clock:
    # a process that has it already is refused, its clock left as it is
    early = sorted(m for m in sys.modules if m.startswith("opportune.components.scheduler"))
    if early:
        pickle.dump(f"the scheduler was imported before the clock could be replaced: {early}", answers)
        answers.flush()
        return
    wall = time.perf_counter
    time.perf_counter = time.process_time
    # HiGHS's interface is imported by the first MIP (mip.py): here, before any
    # solve, so that no pool's CPU budget pays for the import
    import highspy  # noqa: F401
    import pyomo.contrib.solver.solvers.highs  # noqa: F401

    from opportune.components.scheduler import plan

    pickle.dump(READY, answers)
    answers.flush()
    while True:
        try:
            subtasks, building, state, now_s, options = pickle.load(requests)
        except EOFError:
            return
        try:
            w0, c0 = wall(), time.process_time()
            reply = plan(subtasks, building, state, now_s, options)
            answer: object = Solved(reply, time.process_time() - c0, wall() - w0)
        except Exception:  # said to the bench, which stops with it: a bug is never a result
            answer = traceback.format_exc()
        pickle.dump(answer, answers)
        answers.flush()


def main() -> None:
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr: the pipe carries only the answers
    from opportune.components.bench import cpu_clock  # by its name: the bench unpickles its Solved

    cpu_clock.serve(sys.stdin.buffer, answers)


if __name__ == "__main__":
    main()
